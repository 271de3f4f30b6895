"""The thesis study code: reproduction rows, studies, the fuel bound, the lag fit, the model check.

Built on the engine in `mjdrive.scenarios` (config, runner, stack, schedule, outputs, CLI); the
engine imports nothing from here except where a CLI command or a scenario kind names a study.
"""
