"""Whether held-out scenarios are new to the tuner.

See the module notes of :mod:`~cobot_design.tuning.scenarios` (held-out sets).
"""

from __future__ import annotations

from collections.abc import Iterable

from .scenario import Scenario

__all__ = ["coinciding", "check_held_out"]


def _run_key(s: Scenario) -> tuple:
    """What makes a held-out scenario new (module notes: held-out sets).

    The path, the human model with its parameters, and the noise seed of a noisy human:
    sensing, reference mode, duration and robot tolerances do not make a path and an
    operator the tuner trained on unseen.
    """
    noisy = s.make_human().noise_std > 0
    return (
        s.path,
        s.human,
        repr(sorted(s.human_params.items())),
        (s.seed or 0) if noisy else None,
    )


def coinciding(train: Iterable[Scenario], held_out: Iterable[Scenario]) -> list[tuple]:
    """Pairs of a held-out and a training scenario that are not held out from each other.

    The same path and human (model and parameters) with the same noise seed (``None``
    counts as 0), where a noise-free human's (``noise_std = 0``) seed does not count:
    whatever their sensing, reference mode, duration or robot parameters, such a pair
    tests a path and an operator the tuner trained on.

    Parameters
    ----------
    train, held_out : iterable of Scenario

    Returns
    -------
    list of (Scenario, Scenario)
        ``(held_out_scenario, training_scenario)``, in the held-out set's order.
    """
    seen: dict[tuple, Scenario] = {}
    for s in train:
        seen.setdefault(_run_key(s), s)
    return [(h, seen[k]) for h in held_out if (k := _run_key(h)) in seen]


def check_held_out(
    train: Iterable[Scenario],
    held_out: Iterable[Scenario],
    names: tuple[str, str] = ("training", "held-out"),
) -> None:
    """Refuse a held-out scenario that coincides with a training one (:func:`coinciding`).

    Parameters
    ----------
    train, held_out : iterable of Scenario
        The set used first (for a search or a choice) and the set held out from it.
    names : (str, str)
        What the two sets are called in the message.

    Raises
    ------
    ValueError
        Naming the first held-out scenario, the one it repeats, and why.
    """
    pairs = coinciding(train, held_out)
    if not pairs:
        return
    first, second = names
    h, t = pairs[0]
    more = f" ({len(pairs) - 1} more)" if len(pairs) > 1 else ""
    if h.make_human().noise_std > 0:
        why = (
            f"{first} and {second} scenarios share noise seed(s) [{h.seed or 0}] on the "
            f"same path and human: {second} {h.name!r} coincides with {first} {t.name!r}"
        )
    else:
        why = (
            f"{second} scenario {h.name!r} coincides with {first} scenario {t.name!r}: "
            f"human {h.human!r} is noise-free, so its seeds ({h.seed}, {t.seed}) do not "
            f"make the runs differ"
        )
    raise ValueError(
        f"{why} (path {h.path!r}, human {h.human!r}){more}; hold out other paths, "
        f"humans or noise seeds (ScenarioSet.split(..., by=...))"
    )
