"""``reproduce env-curves``: the curves of the ``--env`` runs (trained by ``train --env`` /
``all --env``, the protocol's verbs)."""

from __future__ import annotations

from ... import cli_args


def add_env_curves(sub):
    return cli_args.results_only(sub, "env-curves", "draw the curves of the --env runs "
                                 "(<results>/env_runs/<env>/fig_curves.png)")  # fmt: skip


def handle_env_curves(args) -> int:
    from .curves import draw_all

    return cli_args.printed(draw_all(args.results))
