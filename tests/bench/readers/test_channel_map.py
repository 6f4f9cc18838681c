"""The channel map (TOML): parsing, its rigid combination against a hand calculation, unit checks."""

from pathlib import Path

import numpy as np
import pytest

from bench.readers.channel_map import G_M_S2, ChannelMapError, read_channel_map


def _map(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "map.toml"
    p.write_text(text, encoding="utf-8")
    return p


TWO_Z = """
origin_m = [0.0, 0.0, 0.01]
[[channel]]
name = "left"
direction = "z"
sensitivity_v_per_m_s2 = 0.1
offset_v = 0.02
position_m = [-0.2, 0.0, 0.01]
[[channel]]
name = "right"
direction = "-z"
unit = "g"
position_m = [0.3, 0.0, 0.01]
[assume]
alpha_Rx = { from = "a_z", factor = 0.5 }
"""


def test_two_sensor_map_by_hand(tmp_path):
    m = read_channel_map(_map(tmp_path, TWO_Z))
    # default measured: the sensors fix only a_z (translations touched); alpha_Ry needs "measured"
    assert m.combination.measured == ("a_z",)
    m = read_channel_map(_map(tmp_path, 'measured = ["a_z", "alpha_Ry"]\n' + TWO_Z))
    assert m.combination.measured == ("a_z", "alpha_Ry")
    scale, offset = m.scale_offset(["V", "g"])
    np.testing.assert_allclose(scale, [10.0, G_M_S2])
    np.testing.assert_allclose(offset, [0.2, 0.0])
    # hand: left reads a_z - x alpha_Ry with x = -0.2 -> a_z + 0.2 alpha_Ry; right (axis -z, x = 0.3) reads
    # -(a_z - 0.3 alpha_Ry). For a_z = 1, alpha_Ry = 2: left 1.4 m/s^2, right -(1 - 0.6) = -0.4 m/s^2
    left_v = 0.1 * 1.4 + 0.02
    right_g = -0.4 / G_M_S2
    a = m.combination.process(np.array([[left_v], [right_g]]) * scale[:, None] - offset[:, None])
    np.testing.assert_allclose(a[:, 0], [0, 0, 1.0, 0.5, 2.0, 0], atol=1e-12)
    assert [x.describe() for x in m.combination.assumptions] == [
        "a_x = 0 (not measured)", "a_y = 0 (not measured)", "alpha_Rx = 0.5 x a_z (not measured)",
        "alpha_Rz = 0 (not measured)"]


def test_units_checked_against_the_file(tmp_path):
    m = read_channel_map(_map(tmp_path, TWO_Z))
    assert m.check_units(Path("rec.tdms"), ["V", "g"]) == []
    notes = m.check_units(Path("rec.csv"), [None, "g"])
    assert notes == ["rec.csv: channel 'left' states no unit; taken as V (the map's)"]
    with pytest.raises(ChannelMapError, match=r"channel 'right': unit mismatch: the file says 'm/s\^2'"):
        m.check_units(Path("rec.tdms"), ["V", "m/s^2"])
    with pytest.raises(ChannelMapError, match="give audio_full_scale_v"):
        m.check_units(Path("rec.wav"), ["FS", "FS"])


def test_audio_full_scale_converts_to_volts(tmp_path):
    m = read_channel_map(_map(tmp_path, "audio_full_scale_v = 5.0\n" + TWO_Z.replace('unit = "g"\n', "sensitivity_v_per_m_s2 = 0.5\n")))
    m.check_units(Path("rec.wav"), ["FS", "FS"])
    scale, _ = m.scale_offset(["FS", "FS"])
    np.testing.assert_allclose(scale, [50.0, 10.0])


@pytest.mark.parametrize(("text", "message"), [
    ("[[channel]]\nname = 'a'\ndirection = 'q'\nposition_m = [0, 0, 0]\nsensitivity_v_per_m_s2 = 1\n",
     "channel 'a': direction: must be x, y, z"),
    ("[[channel]]\nname = 'a'\ndirection = 'x'\nposition_m = [0, 0]\nsensitivity_v_per_m_s2 = 1\n",
     "channel 'a': position_m: must be a list of three numbers"),
    ("[[channel]]\nname = 'a'\ndirection = 'x'\nposition_m = [0, 0, 0]\n",
     "channel 'a': missing sensitivity_v_per_m_s2"),
    ("[[channel]]\nname = 'a'\ndirection = 'x'\nposition_m = [0, 0, 0]\nsensitivity_v_per_m_s2 = -1\n",
     "sensitivity_v_per_m_s2: must be positive"),
    ("[[channel]]\nname = 'a'\ndirection = 'x'\nposition_m = [0, 0, 0]\nunit = 'mV'\n", "unit must be one of"),
    ("origin = [0, 0, 0]\n", "unknown key"),
    ("measured = ['a_x', 'a_y']\n[[channel]]\nname = 'a'\ndirection = 'x'\nposition_m = [0, 0, 0]\nunit = 'g'\n",
     "do not determine"),
    ("x = [", "not valid TOML"),
])
def test_bad_maps_name_file_channel_and_key(tmp_path, text, message):
    with pytest.raises(ChannelMapError, match=message):
        read_channel_map(_map(tmp_path, text))
