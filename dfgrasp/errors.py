"""Error hierarchy. Every message says what was wrong and what would have been valid.

An episode's failure is recorded in its result row with the message; nothing here is
raised past the runner.
"""


class DfgraspError(Exception):
    """Base of every error this package raises on purpose."""


class ConfigError(DfgraspError):
    """A suite file, command-line option or environment variable is invalid."""


class UnknownNameError(ConfigError, KeyError):
    """A name is not in its registry; the message lists the known names."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class RunStoppedError(DfgraspError):
    """A run stopped before its end (the disk is full); the message says how to continue."""

    exit_code = 1


class AssetError(DfgraspError):
    """A produce instance, mesh or MJCF file is missing or malformed."""


class MeshImportError(AssetError):
    """An external mesh cannot be turned into a produce instance (the message says why)."""


class DeadlineError(DfgraspError):
    """Work ran past its wall-clock limit (``dfgrasp.jobs.deadline``)."""


class SimulationError(DfgraspError):
    """The simulation became unstable or a scene failed to compile."""


class PerceptionError(DfgraspError):
    """The perception chain found no usable target in the observation."""


class NoGraspError(DfgraspError):
    """No feasible grasp exists (too wide for the gripper, nothing detected): a `no_grasp` episode."""


class ModelError(DfgraspError):
    """An LLM request failed after its retries (network, HTTP status, timeout)."""


class ModelUnreachableError(ModelError):
    """An LLM server gave no usable answer (refused, timed out, dropped the connection, kept
    answering 5xx, or rate-limited the request past its time budget), or its circuit breaker
    is open; the message says which and why."""


class CredentialsError(ModelError, ConfigError):
    """A model needs a key or base URL that is not set; the message names the variable."""


class ReplyParseError(ModelError):
    """A model's reply could not be parsed into a valid value after the bounded retries."""

    def __init__(self, message: str, raw_reply: str = "", messages: tuple = ()) -> None:
        super().__init__(message)
        self.raw_reply = raw_reply
        self.messages = messages  # the conversation that led to it, for the episode record
