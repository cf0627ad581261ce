"""The person at the rig, asked what to do when the tracker has lost the robot or the robot
failed a health check. The rig is parked (safe state) before anyone is asked."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Literal, TextIO

from gaitctl.core.trial import TrialContext

Action = Literal["retry", "override", "skip", "pause"]


@dataclass(frozen=True)
class Decision:
    action: Action
    score: float | None = None  # the operator's own measurement, for "override"


class Operator:
    """Nobody is there (cron, a pipe): every intervention pauses the run, to resume later."""

    def decide(self, reason: str, context: TrialContext) -> Decision:
        return Decision("pause")


_CHOICES = {"r": "retry", "o": "override", "s": "skip", "p": "pause"}


class ConsoleOperator(Operator):
    """Asks at the terminal: retry once repositioned, type the measurement, skip, or pause."""

    def __init__(self, stdin: TextIO | None = None, stdout: TextIO | None = None):
        self.stdin = stdin or sys.stdin
        self.stdout = stdout or sys.stderr

    def decide(self, reason: str, context: TrialContext) -> Decision:
        self._say(f"\ntrial {context.trial} repeat {context.repeat + 1}/{context.repeats}: {reason}\n"
                  "The rig is parked. Reposition the robot, then choose:\n"
                  "  r  retry the repeat    o  override: type the measurement\n"
                  "  s  skip: count it as a failed attempt    p  pause the run (resume later)\n")
        while True:
            answer = self._ask("> ")
            if answer is None:
                return Decision("pause")  # the terminal went away
            action = _CHOICES.get(answer[:1].lower())
            if action == "override":
                score = self._number()
                if score is not None:
                    return Decision("override", score)
            elif action:
                return Decision(action)
            else:
                self._say("  answer r, o, s or p\n")

    def _number(self) -> float | None:
        answer = self._ask("  measurement: ")
        try:
            value = float(answer or "")
        except ValueError:
            value = math.nan
        if math.isfinite(value):
            return value
        self._say(f"  {answer!r} is not a number\n")
        return None

    def _ask(self, prompt: str) -> str | None:
        self._say(prompt)
        line = self.stdin.readline()
        return line.strip() if line else None

    def _say(self, text: str) -> None:
        self.stdout.write(text)
        self.stdout.flush()


def operator_for_terminal() -> Operator:
    return ConsoleOperator() if sys.stdin.isatty() else Operator()
