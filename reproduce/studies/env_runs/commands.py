"""``reproduce env-curves``: the curves of the ``--env`` runs (trained by ``train --env`` /
``all --env``, the protocol's verbs)."""

from __future__ import annotations

from ... import cli_args


def add_env_curves(sub):
    p = sub.add_parser("env-curves", help="draw the curves of the --env runs "
                       "(<results>/env_runs/<env>/fig_curves.png)")  # fmt: skip
    cli_args.results(p)
    return p


def handle_env_curves(args) -> int:
    from .curves import draw_all

    for path in draw_all(args.results):
        print(path)
    return 0
