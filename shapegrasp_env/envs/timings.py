"""Per-stage wall-clock timings reported in ``info["timings_ms"]``."""

from __future__ import annotations

from collections.abc import Iterator, Mapping


class StageTimings(Mapping[str, float]):
    """Read-only mapping stage name -> milliseconds of wall-clock time.

    Two ``StageTimings`` compare equal when they time the same stages: the milliseconds are a
    measurement of the machine, not part of the episode, so seeded episodes (and Gymnasium's
    determinism check, which compares ``info`` dicts) stay equal while timings are reported.
    """

    __slots__ = ("_ms",)

    def __init__(self, ms: Mapping[str, float]) -> None:
        self._ms = {str(k): float(v) for k, v in ms.items()}

    def __getitem__(self, key: str) -> float:
        return self._ms[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._ms)

    def __len__(self) -> int:
        return len(self._ms)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, StageTimings):
            return NotImplemented
        return self._ms.keys() == other._ms.keys()

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v:.1f}" for k, v in self._ms.items())
        return f"StageTimings({inner})"

    def as_dict(self) -> dict[str, float]:
        """Plain dict copy (for JSON)."""
        return dict(self._ms)
