"""de-distill: hindsight transfer of robot policies into Dispatcher/Executor controllers."""

__version__ = "0.1.0"
