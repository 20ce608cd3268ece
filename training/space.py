"""The `tune` stage's search space, as `params.yaml` declares it (tune.space), checked field by field."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

# TrainConfig fields a search may set; the item's name fixes model and hidden, the profile the rest
SEARCHABLE = {"lr": float, "w2": float, "w_vel": float, "w_spread": float, "dropout": float, "input_noise": float, "active_std": float,
              "attention_std": float, "window": int, "epochs": int, "batch_runs": int, "run_length": int,
              "output_init": str}


@dataclass(frozen=True)
class Dimension:
    """One searched setting: a float or int range (optionally log-scaled), or a list of choices."""

    name: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    choices: tuple | None = None

    def suggest(self, trial) -> Any:
        """The trial's value of this setting (an Optuna trial's suggest_*)."""
        if self.choices is not None:
            return trial.suggest_categorical(self.name, list(self.choices))
        if SEARCHABLE[self.name] is int:
            return trial.suggest_int(self.name, int(self.low), int(self.high), log=self.log)
        return trial.suggest_float(self.name, float(self.low), float(self.high), log=self.log)

    def holds(self, value: Any) -> bool:
        """Whether a value lies in this dimension (a default enqueued as the first trial must)."""
        if self.choices is not None:
            return value in self.choices
        return isinstance(value, (int, float)) and not isinstance(value, bool) and self.low <= value <= self.high


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where}: {value!r} is not a number (write 0.0003, not 3e-4: YAML reads that as text)")
    return float(value)


def _dimension(name: str, body: Any) -> Dimension:
    where = f"params.yaml: tune.space.{name}"
    if name not in SEARCHABLE:
        raise ValueError(f"{where}: not a searchable setting (one of {', '.join(sorted(SEARCHABLE))})")
    if not isinstance(body, dict):
        raise ValueError(f"{where}: expected {{low: X, high: Y[, log: true]}} or {{choices: [...]}}")
    unknown = sorted(set(body) - {"low", "high", "log", "choices"})
    if unknown:
        raise ValueError(f"{where}: unknown key {unknown[0]!r} (low, high, log, choices)")
    kind = SEARCHABLE[name]
    if "choices" in body:
        choices = body["choices"]
        if not isinstance(choices, list) or not choices:
            raise ValueError(f"{where}.choices: expected a non-empty list")
        for c in choices:
            if kind is str and not isinstance(c, str) or kind is not str and isinstance(c, str):
                raise ValueError(f"{where}.choices: {c!r} is not a {kind.__name__}")
            if kind is not str:
                _number(f"{where}.choices", c)
        return Dimension(name, choices=tuple(choices))
    if kind is str:
        raise ValueError(f"{where}: a text setting takes choices: [...]")
    if "low" not in body or "high" not in body:
        raise ValueError(f"{where}: expected low and high (or choices)")
    low, high = _number(f"{where}.low", body["low"]), _number(f"{where}.high", body["high"])
    log = body.get("log", False)
    if not isinstance(log, bool):
        raise ValueError(f"{where}.log: expected true or false")
    if not low <= high or (log and low <= 0):
        raise ValueError(f"{where}: low {low} and high {high} make no range{' on a log scale' if log else ''}")
    return Dimension(name, low, high, log)


def parse_space(raw: Any) -> list[Dimension]:
    """The dimensions of `tune.space`, in their names' order (an Optuna study's order must not depend on YAML's)."""
    if raw is None:
        return []
    if not isinstance(raw, dict):
        raise ValueError("params.yaml: tune.space: expected a mapping of settings to ranges")
    return [_dimension(str(name), raw[name]) for name in sorted(raw, key=str)]


def profile_point(kind: str, hidden: int, base: dict[str, Any], dims: list[Dimension]) -> dict[str, Any] | None:
    """The profile's own value of every searched setting (TrainConfig's where it sets none); None when one lies
    outside its dimension, so that the profile cannot be trial 0."""
    from .trainer import config

    own = asdict(config(kind, hidden, base))
    point = {d.name: own[d.name] for d in dims if d.holds(own[d.name])}
    return point if len(point) == len(dims) else None
