"""The command line: output formats and one-line errors with exit status 2."""

import json

from bench.cli.main import main


def test_model_modes_json(capsys):
    assert main(["model", "modes", "--model", "paper", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["model"] == "paper"
    assert [m["mode"] for m in out["modes"]] == list(range(1, 9))
    assert out["modes"][0] == {"mode": 1, "frequency_hz": 39.7, "type": "coriolis"}
    assert {m["type"] for m in out["modes"]} == {"coriolis", "in-plane", "actuation"}


def test_bad_model_name_is_one_line_exit_2(capsys):
    assert main(["model", "modes", "--model", "nope"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "nope" in err


def test_bad_config_key_is_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[model]\nnmae = 'paper'\n")
    assert main(["config", "show", "--config", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "model.nmae" in err


def test_config_show_prints_toml(capsys):
    import tomllib

    assert main(["config", "show"]) == 0
    tree = tomllib.loads(capsys.readouterr().out)
    assert tree["model"]["name"] == "paper"
