"""The config tree: defaults, overrides, validation."""

import subprocess
import sys
import tomllib
from importlib import resources

import pytest
import tomli_w

import paramdoc
from bench.config import (
    BenchConfig,
    ConfigError,
    build,
    default_config,
    default_files,
    dumps,
    load_config,
    merge,
    render,
    validate,
)
from bench.transport.params import TransportParams
from meter.paper_model import PaperModelParams
from stewart.params import PlatformParams


def test_defaults_round_trip_through_toml(tmp_path):
    cfg = load_config()
    path = tmp_path / "cfg.toml"
    path.write_text(dumps(cfg))
    assert load_config(path) == cfg


def test_override_subset(tmp_path):
    path = tmp_path / "cfg.toml"
    path.write_text("[model.paper]\ndamping_ratio = 0.003\n")
    cfg = load_config(path)
    assert cfg["model"]["paper"]["damping_ratio"] == 0.003
    assert cfg["model"]["name"] == load_config()["model"]["name"]


def test_unknown_key_is_named():
    with pytest.raises(ConfigError, match="model.paper.dampig"):
        merge(load_config(), {"model": {"paper": {"dampig": 1.0}}})


def test_wrong_type_is_named():
    with pytest.raises(ConfigError, match="model.name"):
        merge(load_config(), {"model": {"name": 3}})


def test_invalid_value_is_named():
    table = dict(load_config()["model"]["paper"], damping_ratio=-1.0)
    with pytest.raises(ConfigError, match="damping_ratio"):
        build(PaperModelParams, table, "model.paper")


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match="nope.toml"):
        load_config(tmp_path / "nope.toml")


# ------------------------------------------------------------------------------- one source of truth
def _walk(cls, where=""):
    """(dotted key, field) of every documented leaf of ``cls``, recursively."""
    for f in paramdoc.config_fields(cls):
        key = f"{where}.{f.name}" if where else f.name
        if paramdoc.is_table(f):
            yield from _walk(f.metadata[paramdoc.TABLE], key)
        else:
            yield key, f


def test_shipped_defaults_are_the_generated_files():
    """bench/defaults/*.toml are generated (`python -m bench.config --write-defaults`): never edited by hand."""
    folder = resources.files("bench.defaults")
    shipped = sorted(p.name for p in folder.iterdir() if p.name.endswith(".toml"))
    generated = default_files()
    assert shipped == sorted(generated)
    for name, text in generated.items():
        assert (folder / name).read_text(encoding="utf-8") == text, f"{name} is stale: run python -m bench.config --write-defaults"


def test_shipped_files_hold_the_dataclass_defaults():
    tree = {}
    for p in resources.files("bench.defaults").iterdir():
        if p.name.endswith(".toml"):
            tree.update(tomllib.loads(p.read_text(encoding="utf-8")))
    assert tree == default_config()


def test_every_key_has_doc_and_unit():
    for key, f in _walk(BenchConfig):
        assert f.metadata[paramdoc.DOC].strip(), f"{key} has no documentation"
        default = f.metadata[paramdoc.DEFAULT]
        if isinstance(default, int | float) and not isinstance(default, bool):
            assert f.metadata[paramdoc.UNIT], f"{key} is a number without a unit ('-' if dimensionless)"
    for cls in (BenchConfig, PaperModelParams, PlatformParams, TransportParams):
        assert "Parameters\n----------" in cls.__doc__


def test_every_section_builds_from_its_defaults():
    cfg = validate(default_config())
    assert cfg.experiments.table2.a_z_rms_m_s2 == (0.0078, 0.0091, 0.0174, 0.0527, 0.1684)
    assert cfg.platform.legs.stiffness_n_m.tolist() == [111000.0] * 6
    assert cfg.transport == TransportParams()


def test_library_defaults_need_no_bench():
    code = ("import sys; from meter.lowpass import LowPassParams; from stewart.params import PlatformParams; "
            "from estimator.welch import WelchParams; from meter.fem.params import FemParams; "
            "assert LowPassParams().cutoff_hz == 5.0 and PlatformParams().mass_kg == 12.0; "
            "assert WelchParams().nfft == 32768 and FemParams().tube.density_kg_m3 == 8000.0; "
            "assert not [m for m in sys.modules if m == 'bench' or m.startswith('bench.')]")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_transport_does_not_read_the_config():
    code = ("import sys; import bench.transport.launcher, bench.transport.router, bench.transport.demo; "
            "assert 'bench.config' not in sys.modules, 'bench.transport imports bench.config'")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_transport_params_json_round_trip():
    p = TransportParams(lease_ms=500, listen=("tcp/127.0.0.1:1",))
    assert TransportParams.from_json(p.to_json()) == p
    with pytest.raises(ValueError, match="nope"):
        TransportParams.from_json('{"nope": 1}')


@pytest.mark.parametrize(("override", "key"), [
    ({"single_direction": {"directions": ["y", "sideways", "z"]}}, "experiments.single_direction.directions"),
    ({"single_direction": {"force_rms": [0.6, 0.1]}}, "experiments.single_direction.force_rms"),
    ({"table2": {"excitation": "sine"}}, "experiments.table2.excitation"),
    ({"broadband": {"force_rms": [6.0, 6.0, 6.0, 0.8, 0.8, -1.0]}}, "experiments.broadband.force_rms"),
    ({"block_size": 0}, "experiments.block_size"),
])
def test_experiments_are_typed_and_errors_name_the_key(tmp_path, override, key):
    path = tmp_path / "cfg.toml"
    path.write_text(tomli_w.dumps({"experiments": override}))
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_config(path)


def test_render_keeps_docs_units_and_values(tmp_path):
    path = tmp_path / "cfg.toml"
    path.write_text("[meter.lowpass]\ncutoff_hz = 4.5\n")
    cfg = load_config(path)
    text = render(cfg)
    assert tomllib.loads(text) == cfg
    assert "cutoff_hz = 4.5  # [Hz]" in text
    assert "# Reading of the paper's \"10 Hz band-pass around omega_3\"" in text
    assert "query_timeout_s = 2.0  # [s]" in text


def test_config_show_prints_comments_and_units(tmp_path):
    from click.testing import CliRunner

    from bench.cli.main import cli

    path = tmp_path / "cfg.toml"
    path.write_text("[transport]\nlease_ms = 700\n")
    result = CliRunner().invoke(cli, ["config", "show", "--config", str(path)])
    assert result.exit_code == 0, result.output
    assert "lease_ms = 700  # [ms]" in result.output
    assert "# Link lease: zenoh closes a link that stays silent" in result.output
    assert tomllib.loads(result.output)["transport"]["lease_ms"] == 700
