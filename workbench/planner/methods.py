"""Methods as compositions of parts chosen once: a displacement (what the step QP is asked to follow) and an
unblocking (what happens at a dead-lock), run by a driver: the paper's loop (``stepper.Stepper``) or escape's
tree of runs (``escape.EscapeStepper``). This registry is data only; ``drivers.make_stepper`` is the one place
that turns a method name into a stepper, and the command line, the benchmark and the GUI all call it.

| method      | displacement            | unblocking                      | source                         |
|-------------|-------------------------|---------------------------------|--------------------------------|
| constraints | goal (eq. 2, 3, 6)      | none: a dead-lock ends the plan | section 2.1                    |
| facet       | goal + facet switch     | none                            | section 2.2 (ablation)         |
| full        | goal + facet switch     | local graph + A* sub-goals      | sections 2-3, the paper        |
| apf         | potential field         | none                            | Khatib, the classic baseline   |
| lookahead   | goal + facet switch     | local graph, trial-run sub-goals| beyond the paper               |
| escape      | (runs of facet)         | bidirectional tree of runs      | beyond the paper               |
"""

from __future__ import annotations

from dataclasses import dataclass


from workbench.errors import ParameterError


@dataclass(frozen=True)
class MethodSpec:
    name: str
    displacement: str  # "goal", "facet", "apf"
    unblocking: str  # "none", "local_graph", "lookahead", or "tree" (escape's runs and tree)
    paper: bool  # part of the paper's method (or its ablation), not an addition
    summary: str


REGISTRY: dict[str, MethodSpec] = {
    "full": MethodSpec("full", "facet", "local_graph", True,
                       "the paper: eq. 7-8 facet switch, zig-zag detection, local graph with A*, sub-goals"),
    "constraints": MethodSpec("constraints", "goal", "none", True,
                              "Faverjon's constraints method alone (section 2.1)"),
    "facet": MethodSpec("facet", "facet", "none", True,
                        "constraints method + the two-displacement step (eq. 7-8), no graph (ablation)"),
    "apf": MethodSpec("apf", "apf", "none", False, "Khatib's artificial potential field (baseline)"),
    "lookahead": MethodSpec("lookahead", "facet", "lookahead", False,
                            "beyond the paper: full, whose sub-goals must pass a short trial run"),
    "escape": MethodSpec("escape", "goal", "tree", False,
                         "beyond the paper: bidirectional tree whose edges are constraints-method runs"),
}


def method_names() -> tuple[str, ...]:
    return tuple(REGISTRY)


def spec(method: str) -> MethodSpec:
    try:
        return REGISTRY[method]
    except KeyError:
        raise ParameterError(f"unknown method {method!r} (one of {', '.join(REGISTRY)})") from None
