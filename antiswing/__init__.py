"""antiswing: automation of laboratory tower and gantry cranes (Omar & Nayfeh 2005).

The package root holds what every room uses: the crane parameter file (`config`), recordings
(`recording`), the errors (`errors`) and careful file reading (`files`); the rooms are `sim`
(plant physics), `control` (the paper's laws and their design), `drivers`, `daemon` (the
service), `ident` (the model workbench) and `console`. docs/architecture.md maps them.
"""

__version__ = "0.1.0"

from antiswing.exports import lazy as _lazy  # noqa: E402  (after __version__: modules read it)
from antiswing.kernel_cache import configure as _configure_kernel_cache  # noqa: E402

_configure_kernel_cache()   # before any room imports numba (antiswing/kernel_cache.py: why)

_PUBLIC = {
    "CraneConfig": "config", "load_config": "config", "loads_config": "config",
    "save_config": "config", "config_from_dict": "config", "default_config": "config",
    "paper_config": "config",
    "CHANNELS": "recording", "Recording": "recording", "RecordingWriter": "recording",
    "read_recording": "recording", "read_inputs": "recording", "write_recording": "recording",
    "AntiswingError": "errors",
}
__all__ = ["__version__", *_PUBLIC]
__getattr__, __dir__ = _lazy(__name__, _PUBLIC)
