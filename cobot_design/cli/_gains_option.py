"""The ``--gains-file PATH`` option shared by simulate, reproduce, stability and export-c."""

from __future__ import annotations

import argparse

HELP = "gains.json as `cobot-design tune` writes it ({controller, gains: {name: value}})"


def add_gains_file_argument(
    p: argparse.ArgumentParser | argparse._ArgumentGroup, help: str = HELP
) -> None:
    """Add ``--gains-file PATH`` to ``p``."""
    p.add_argument("--gains-file", default=None, metavar="PATH", help=help)


def gains_from_file(
    path: str | None, controller: str | None, default: str, experiment: str | None = None
) -> tuple[str, dict[str, float]]:
    """The controller to run and the gains of ``--gains-file`` (empty without a file).

    The file's controller is used when ``--controller`` is not given (``None``); a
    different one given explicitly is an error naming both. ``experiment`` (the path,
    e.g. ``"circle"``) selects the file's gains for that experiment where it has them.
    """
    if path is None:
        return controller or default, {}
    from ..tuning.gains_file import load_gains_file

    file_ctrl, gains = load_gains_file(path, experiment)
    if controller is not None and controller != file_ctrl:
        raise ValueError(
            f"--gains-file {path} holds gains of controller {file_ctrl!r}, "
            f"not of --controller {controller!r}"
        )
    return file_ctrl, gains
