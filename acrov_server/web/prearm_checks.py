"""The pre-dive checks the web side computes: the gains' stability verdict and the plan's feasibility.

The validator can take a quarter of a second (an L1 design), so it runs in a worker process
(:mod:`acrov_server.jobs.offload`), never in a control period; its verdict is kept per
controller and gains, so the console's checklist, polled while disarmed, asks it once per
change. The plan's verdict is the scenario's plan's, computed once at start.
"""

from __future__ import annotations

import json
from acrov_core.controllers.base import ControllerContext

from acrov_server.control.prearm import CheckResult, judged
from acrov_server.control.supervisor import StateSnapshot
from acrov_server.jobs.offload import Offload
from acrov_server.jobs.work import GainCheck, check_gains, sendable_controller
from acrov_server.settings import CheckSetting, Settings

__all__ = ["WebPrearm"]


class WebPrearm:
    """The web side's checks for one runtime (the verdict of the gains flown, cached by their value).

    Parameters
    ----------
    plan_errors : list of str
        Why the scenario's plan is not feasible with this vehicle, pool and thrusters (empty: it is).
    plan_name : str
        The plan's name, for the sentence.
    """

    def __init__(self, plan_errors: list[str], plan_name: str) -> None:
        self.plan_errors = list(plan_errors)
        self.plan_name = plan_name
        self._verdict: tuple[str, GainCheck] | None = None

    async def results(self, settings: Settings, snapshot: StateSnapshot, offload: Offload,
                      context: ControllerContext) -> tuple[CheckResult, ...]:
        """Both checks now, judged by ``settings``; the validator runs in ``offload``'s worker (cached per gains)."""
        wanted = settings.prearm_settings()
        gains = await self._gains(snapshot, offload, context, wanted["gains"]) if wanted["gains"] != "off" else None
        plan = judged("plan", wanted["plan"], self._plan_problem(), f"the plan {self.plan_name!r} is feasible here")
        return (gains if gains is not None else judged("gains", "off", None, ""), plan)

    def _plan_problem(self) -> str | None:
        if not self.plan_errors:
            return None
        more = f" (and {len(self.plan_errors) - 1} more)" if len(self.plan_errors) > 1 else ""
        return (f"the plan {self.plan_name!r} cannot be flown here: {self.plan_errors[0]}{more}; choose another "
                "scenario or plan")

    async def _gains(self, snap: StateSnapshot, offload: Offload, context: ControllerContext,
                     setting: CheckSetting) -> CheckResult:
        key = snap.controller + json.dumps(snap.gains, sort_keys=True)
        cached = self._verdict
        if cached is None or cached[0] != key:
            verdict = await offload.run(check_gains, sendable_controller(snap.controller), dict(snap.gains), {},
                                        context)
            cached = self._verdict = (key, verdict)
        return self._judge(snap.controller, cached[1], setting)

    @staticmethod
    def _judge(controller: str, verdict: GainCheck, setting: CheckSetting) -> CheckResult:
        if not verdict.ok:
            first = verdict.errors[0] if verdict.errors else "refused"
            return judged("gains", setting, f"the validator finds {controller}'s gains unsafe: {first}; revert them "
                          "(Revert) or edit them", "")
        result = judged("gains", setting, None, f"{controller}'s gains pass the stability validator")
        if verdict.warnings and result.state == "pass":
            return CheckResult("gains", "warn", f"{controller}'s gains pass, with a warning: {verdict.warnings[0]}")
        return result
