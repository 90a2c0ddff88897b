"""The old path of the run entry points: :mod:`core.flight` holds them."""
from .flight import simulate_batch, simulate_one  # noqa: F401
