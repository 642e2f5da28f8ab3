"""The error base of every armhil tool (host, plant, launcher)."""


class ArmhilError(Exception):
    """An error armhil reports to a user as one clear line.
    A CLI exits with exit_code: 2 for bad input or set-up, by default."""

    exit_code = 2


class RejectedError(ArmhilError):
    """The firmware answered and said no, or did not answer at all (exit code 1)."""

    exit_code = 1
