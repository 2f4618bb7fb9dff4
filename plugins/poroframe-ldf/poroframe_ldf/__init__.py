"""poroframe-ldf: the in-vivo laser-Doppler (LDF) recordings as a poroframe plugin — the ``ldf`` calibration target and the ``poroframe experiment`` command."""

from poroframe.core.hookspecs import hookimpl


@hookimpl
def poroframe_register_targets(register):
    from poroframe_ldf.target import LDF

    register(LDF)


@hookimpl
def poroframe_register_commands(register):
    from poroframe_ldf.command import EXPERIMENT

    register(EXPERIMENT)
