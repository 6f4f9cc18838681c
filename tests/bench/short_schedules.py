"""Short schedules of the campaign for the tests: a 9 s broadband multi-sine and a quick controller.

With the controller's settings below the controlled broadband run is 21 s: a 9 s pre-test (2 Hz lines),
0.5 s of quiet, one ramp level and one correction at full level (1.25 s each), then the 9 s of realisations (0.5 s periods, 6
realisations of 1 + 2 periods); the transient period is as long as the settling time.
"""

#: 0.5 s periods, 6 realisations of 1 + 2 periods: 9 s of realisations.
BROADBAND_9S = {"period_s": 0.5, "n_realisations": 6, "transient_periods": 1, "periods_per_realisation": 2}
#: A quick controller: 2 Hz pre-test lines (0.5 s periods), 0.5 s quiet and settling, one ramp level, one
#: correction.
QUICK_CONTROLLER = {"pretest": {"line_spacing_hz": 2.0}, "quiet_s": 0.5, "settle_s": 0.5, "ramp_db": [-6.0],
                    "control_updates": 1}
#: The controlled broadband run with these settings [s].
CONTROLLED_BROADBAND_S = 21.0
