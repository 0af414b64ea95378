"""The one exception family of handmap: every error says what was wrong and what would have worked."""


class HandmapError(Exception):
    """Base of every error handmap raises on purpose."""


class ModelError(HandmapError):
    """A hand model file is missing, malformed or inconsistent (names the file and the key)."""


class ConfigError(HandmapError):
    """A mapper setting is out of its valid range (names the field and the valid range)."""


class InputError(HandmapError):
    """Joint angles given to the mapper are not usable (wrong shape, NaN or infinite)."""


class TrajectoryFileError(HandmapError):
    """A trajectory CSV file cannot be read (names the row and the column)."""


class UnknownJoint(HandmapError):
    """A joint name that is not one of the valid ones (names them)."""

    def __init__(self, name: str, valid: tuple[str, ...]) -> None:
        super().__init__(f"unknown joint {name!r}; valid: {', '.join(valid)}")
        self.name = name


class GloveProfileError(HandmapError):
    """A glove profile, calibration or raw recording that does not fit (names the file, the key and what would fit)."""
