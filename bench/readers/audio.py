"""Multichannel WAV and FLAC recordings (sound-card recorders, handheld loggers) through soundfile.

Samples are read as float64 fractions of the converter's full scale (soundfile's normalisation of the
integer PCM codes), so the unit is ``FS``: the channel map converts to volts with the recorder's full-scale
voltage. Channels are named ``ch0``, ``ch1``, ...; chunks come from ``SoundFile.read(frames)``.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from bench.readers.record_base import Record, RecordError

#: Unit of audio samples: fraction of the recorder's full scale.
FULL_SCALE_UNIT = "FS"


class AudioRecord(Record):
    format = "audio"

    def __init__(self, path: Path) -> None:
        import soundfile

        try:
            self._sf = soundfile.SoundFile(str(path))
        except Exception as exc:  # soundfile.LibsndfileError and RuntimeError on bad files
            raise RecordError(f"{path}: not a readable audio file ({exc})") from None
        n_ch = self._sf.channels
        super().__init__(path, [f"ch{i}" for i in range(n_ch)], [FULL_SCALE_UNIT] * n_ch,
                         float(self._sf.samplerate), self._sf.frames)

    def chunks(self, size: int) -> Iterator[np.ndarray]:
        self._sf.seek(0)
        while True:
            x = self._sf.read(size, dtype="float64", always_2d=True)
            if x.shape[0] == 0:
                return
            yield x.T

    def close(self) -> None:
        self._sf.close()
