"""The benchmark's peers, one entry each: the module that plans, its planning function and its settings.

Every peer's function takes ``(problem, *, time_limit_s, params, seed)`` and returns an ``RRTResult`` whose path
went through the dense verifier (``rrtconnect.finish_path``). What ``summary.json`` records of a peer is its
module's ``settings(method)`` where it has one (OMPL's two settings), else its ``SETTINGS`` and whether
``available()`` (the peer is installed). A new peer adds a module and a line here, not a branch in the runner.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Peer:
    module: str
    planner: str  # name of the planning function in ``module``


PEERS: dict[str, Peer] = {
    "rrtconnect": Peer("workbench.bench.rrtconnect", "plan_rrtconnect"),
    "rrtconnect_coarse": Peer("workbench.bench.rrtconnect", "plan_rrtconnect_coarse"),
    "roboplan": Peer("workbench.bench.roboplan_peer", "plan_roboplan"),
    "vamp": Peer("workbench.bench.vamp_peer", "plan_vamp"),
    "pyroboplan_rrtconnect": Peer("workbench.bench.pyroboplan_peer", "plan_pyroboplan_rrtconnect"),
}


def run_peer(method: str, problem, *, time_limit_s: float, params, seed: int):
    peer = PEERS[method]
    plan = getattr(importlib.import_module(peer.module), peer.planner)
    return plan(problem, time_limit_s=time_limit_s, params=params, seed=seed)


def settings(method: str) -> dict[str, Any]:
    module = importlib.import_module(PEERS[method].module)
    if hasattr(module, "settings"):
        return module.settings(method)
    return dict(module.SETTINGS, installed=module.available())
