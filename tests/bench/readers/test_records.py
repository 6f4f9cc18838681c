"""Each recording reader on a small file written by the library that owns the format, with known content."""

import numpy as np
import pytest

from bench.readers.records import RecordError, open_record

FS = 2000.0
N = 5003
DATA = np.vstack([np.sin(2 * np.pi * 7.0 * np.arange(N) / FS), np.linspace(-0.5, 0.5, N),
                  0.25 * np.cos(2 * np.pi * 31.0 * np.arange(N) / FS)])
NAMES = ("ai0", "ai1", "ai2")


def _all(rec, size):
    blocks = list(rec.chunks(size))
    assert all(b.shape[1] <= size for b in blocks)
    return np.concatenate(blocks, axis=1)


def _check(rec, data=DATA, rtol=1e-12, atol=0.0):
    assert rec.n_samples == data.shape[1]
    for size in (240, 1000, 24000):
        np.testing.assert_allclose(_all(rec, size), data, rtol=rtol, atol=atol)


def test_tdms_written_by_nptdms(tmp_path):
    from nptdms import ChannelObject, TdmsWriter

    path = tmp_path / "rec.tdms"
    with TdmsWriter(str(path)) as w:
        for k0 in range(0, N, 2000):  # several segments, as a DAQ writes them
            w.write_segment([ChannelObject("daq", n, DATA[i, k0:k0 + 2000],
                                           properties={"wf_increment": 1 / FS, "unit_string": "V"})
                             for i, n in enumerate(NAMES)])
    with open_record(path) as rec:
        assert rec.format == "tdms" and rec.channels == NAMES and rec.units == ("V",) * 3
        assert rec.fs_hz == pytest.approx(FS)
        _check(rec)


def test_tdms_without_wf_increment_has_no_rate(tmp_path):
    from nptdms import ChannelObject, TdmsWriter

    path = tmp_path / "norate.tdms"
    with TdmsWriter(str(path)) as w:
        w.write_segment([ChannelObject("g", n, DATA[i]) for i, n in enumerate(NAMES)])
    with open_record(path) as rec:
        assert rec.fs_hz is None and rec.units == (None,) * 3


def test_uff58_written_by_pyuff(tmp_path):
    import pyuff

    path = tmp_path / "rec.uff"
    t = np.arange(N) / FS
    sets = [pyuff.prepare_58(binary=0, id1=n, id2="", id3="", id4="", id5="", func_type=1, rsp_node=i + 1,
                             rsp_dir=3, ref_node=0, ref_dir=0, abscissa_spec_data_type=17,
                             abscissa_axis_units_lab="s", ordinate_spec_data_type=12, ordinate_axis_units_lab="V",
                             orddenom_spec_data_type=0, orddenom_axis_units_lab="", data=DATA[i], x=t)
            for i, n in enumerate(NAMES)]
    pyuff.UFF(str(path)).write_sets(sets, mode="overwrite")
    with open_record(path) as rec:
        assert rec.format == "uff58" and rec.channels == NAMES and rec.units == ("V",) * 3
        assert rec.fs_hz == pytest.approx(FS, rel=1e-9)
        _check(rec, rtol=1e-10, atol=1e-12)  # ASCII 58 keeps ~13 digits


@pytest.mark.parametrize(("suffix", "subtype"), [(".wav", "PCM_24"), (".flac", "PCM_16"), (".wav", "FLOAT")])
def test_audio_written_by_soundfile(tmp_path, suffix, subtype):
    import soundfile

    path = tmp_path / f"rec{suffix}"
    soundfile.write(str(path), 0.9 * DATA.T, int(FS), subtype=subtype)
    with open_record(path) as rec:
        assert rec.format == "audio" and rec.channels == ("ch0", "ch1", "ch2") and rec.units == ("FS",) * 3
        assert rec.fs_hz == FS
        lsb = {"PCM_24": 2.0**-23, "PCM_16": 2.0**-15, "FLOAT": 1e-7}[subtype]
        _check(rec, 0.9 * DATA, rtol=0, atol=lsb)


def test_csv_with_rate_comment_and_with_time_column(tmp_path):
    a = tmp_path / "a.csv"
    a.write_text("# sample_rate_hz: 2000\n# units: V, V, m/s^2\nai0,ai1,ai2\n"
                 + "".join(",".join(repr(float(v)) for v in DATA[:, k]) + "\n" for k in range(N)))
    with open_record(a) as rec:
        assert rec.channels == NAMES and rec.units == ("V", "V", "m/s^2") and rec.fs_hz == FS
        _check(rec)
    b = tmp_path / "b.csv"
    b.write_text("time_s,ai0,ai1,ai2\n" + "".join(
        f"{k / FS:.6f}," + ",".join(repr(float(v)) for v in DATA[:, k]) + "\n" for k in range(N)))
    with open_record(b) as rec:
        assert rec.channels == NAMES and rec.units == (None,) * 3 and rec.fs_hz == pytest.approx(FS, rel=1e-9)
        _check(rec)


def test_csv_bad_number_names_line_and_channel(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("# sample_rate_hz: 100\nx,y\n1,2\n3,oops\n")
    with open_record(p) as rec, pytest.raises(RecordError, match=r"bad.csv:4: channel 'y': 'oops' is not a number"):
        _all(rec, 10)


def test_csv_gap_in_time_axis(tmp_path):
    p = tmp_path / "gap.csv"
    rows = [f"{k / 100:.4f},{k}\n" for k in range(50) if k != 20]
    p.write_text("time_s,x\n" + "".join(rows))
    with open_record(p) as rec, pytest.raises(RecordError, match="not uniform"):
        _all(rec, 1000)


@pytest.mark.parametrize("save", [np.savez, np.savez_compressed])
def test_npz_written_by_numpy(tmp_path, save):
    path = tmp_path / "rec.npz"
    save(path, data=np.ascontiguousarray(DATA.T), fs_hz=FS, channels=np.array(NAMES), units=np.array(["V"] * 3))
    with open_record(path) as rec:
        assert rec.format == "npz" and rec.channels == NAMES and rec.units == ("V",) * 3 and rec.fs_hz == FS
        _check(rec)


def test_npz_float32_and_no_metadata(tmp_path):
    path = tmp_path / "bare.npz"
    np.savez(path, data=np.ascontiguousarray(DATA.T.astype(np.float32)))
    with open_record(path) as rec:
        assert rec.channels == ("ch0", "ch1", "ch2") and rec.fs_hz is None
        _check(rec, DATA.astype(np.float32).astype(float))


def test_unknown_extension_and_missing_file(tmp_path):
    p = tmp_path / "x.mat"
    p.write_bytes(b"")
    with pytest.raises(RecordError, match="unknown recording format"):
        open_record(p)
    with pytest.raises(RecordError, match="no such file"):
        open_record(tmp_path / "none.tdms")
