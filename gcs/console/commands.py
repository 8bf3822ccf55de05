"""Textual's command palette (ctrl+p) over every operator action."""

from __future__ import annotations

from functools import partial

from textual.command import DiscoveryHit, Hit, Hits, Provider

from gcs.console.actions import ACTIONS, OperatorAction


class OperatorCommands(Provider):
    """Each action by its title; the help line says why it is impossible right now, if it is."""

    def _help(self, a: OperatorAction) -> str:
        session = getattr(self.app, "session", None)
        not_now = session.refusal(a.refusal) if session and a.refusal else None
        return f"{a.help}  (not now: {not_now.message})" if not_now else a.help

    async def discover(self) -> Hits:
        for a in ACTIONS:
            yield DiscoveryHit(a.title, partial(self.app.run_action, a.action), help=self._help(a))

    async def search(self, query: str) -> Hits:
        matcher = self.matcher(query)
        for a in ACTIONS:
            score = matcher.match(a.title)
            if score > 0:
                yield Hit(
                    score,
                    matcher.highlight(a.title),
                    partial(self.app.run_action, a.action),
                    help=self._help(a),
                )
