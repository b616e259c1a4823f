"""The world: a robot, its payload and the obstacles of a scene, their pairs and the broad and narrow phases.

Pinocchio places the robot's and the payload's geometries; the obstacles are coal geometries at fixed world
placements beside them (``coal_pairs``), so that building a world costs a list entry per obstacle, not a
pinocchio object and its pairs. Geometry ids run over the robot, the payload, then the obstacles (a cloud's
tiles). Pairs are ordered so that side 1 is always a moving (robot or payload) geometry: the normal of a result points
from the robot side to the other side, and ``p2 - p1 == d * n`` (signed distance, negative in penetration).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import coal
import numpy as np
import pinocchio as pin

from workbench._arrays import writable
from workbench.collision._packed import Packed
from workbench.collision._shape_kinds import CONTACT_CLEAR_M
from workbench.collision.coal_pairs import CoalPairs
from workbench.geometry.cloud import CloudTile, load_voxel_cloud
from workbench.geometry.polytope import Polytope
from workbench.geometry.shapes import collision_geometry, local_aabb_half, polytope, se3
from workbench.model.kinematics import ChainKinematics, FrameIK, kinematics_compiled
from workbench.model.reach import REACH_MARGIN_M, bounding_sphere as _bounding_sphere, robot_reach
from workbench.model.robot import Robot, load_robot
from workbench.scene.model import Obstacle, Payload, Pose, Scene, Shape

ROBOT_OBSTACLE, PAYLOAD_OBSTACLE, PAYLOAD_ROBOT, SELF = 0, 1, 2, 3
PAIR_KINDS = ("robot-obstacle", "payload-obstacle", "payload-robot", "self")
GJK_TOLERANCE = 1e-10  # tighter than coal's 1e-6 default: finite-difference gradients need it, costs nothing
CLEARANCE_FIRST_M = 0.1  # clearance sorts the pairs with bounds below this first (then 4x, 16x, ...), m
GJK_MAX_ITERATIONS = 1000  # the default 128 stops short on some box/hull pairs, giving 0.1 mm noise


@dataclass(frozen=True)
class ObstacleInfo:
    index: int  # index in the scene's obstacle tuple
    name: str
    geom_id: int
    rotation: np.ndarray  # (3, 3) world from local
    translation: np.ndarray  # (3,) m
    half: np.ndarray  # (3,) local bounding box half extents, m
    shape: Shape | None  # None: a cloud's tile
    is_box: bool = False
    offset: np.ndarray | None = None  # a cloud tile: its origin in the obstacle's frame, m

    @cached_property
    def polytope(self) -> Polytope | None:
        """Its facets (None: smooth, or a cloud's tile), built at the first pair that reads them: a thousand
        obstacles cost nothing until the robot comes near one."""
        return polytope(self.shape) if self.shape is not None else None


class World:
    """Everything the proximity layer and the collision checks need, built once per scene."""

    def __init__(self, robot: Robot, obstacles: tuple[Obstacle, ...] = (), payload: Payload | None = None):
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        # None: not a chain of 1-DoF joints, or the kernels are not compiled (then pinocchio's calls are cheaper)
        self.chain = ChainKinematics.from_model(self.model) if kinematics_compiled() else None
        self._ee_ik = FrameIK.from_model(self.model, robot.ee_frame_id) if self.chain is not None else None
        self.obstacles = tuple(obstacles)
        self.payload = payload
        self._build()

    @classmethod
    def from_scene(cls, scene: Scene) -> "World":
        return cls(load_robot(scene.robot), scene.obstacles, scene.payload)

    # ------------------------------------------------------------------------------------------ building
    def _build(self) -> None:
        self._constraint_ids = None  # local_graph.constraint_ids: per-pair constraint numbers, recomputed on demand
        self._pinocchio_geometry = None  # pinocchio_geometry(): the whole world in pinocchio, built on demand
        robot = self.robot
        cm = pin.GeometryModel()  # the robot and its payload: the geometries the joints place
        for g in robot.collision_model.geometryObjects:
            cm.addGeometryObject(g.copy())
        self.n_robot_geoms = len(cm.geometryObjects)
        self.payload_geom: int | None = None
        ee = robot.model.frames[robot.ee_frame_id]
        if self.payload is not None:
            placement = ee.placement * se3(self.payload.pose)
            go = pin.GeometryObject(self.payload.name, int(ee.parentJoint), placement,
                                    collision_geometry(self.payload.shape))
            self.payload_geom = int(cm.addGeometryObject(go))
        # Every geometry by id: the robot's and the payload's (pinocchio's ids), then each obstacle (or cloud
        # tile) at a fixed world placement, outside pinocchio (coal_pairs.py says why).
        self.geometries = [g.geometry for g in cm.geometryObjects]
        self.geom_placement: list[pin.SE3] = [pin.SE3(g.placement) for g in cm.geometryObjects]
        parent = [int(g.parentJoint) for g in cm.geometryObjects]
        self.geom_names = [g.name for g in cm.geometryObjects]
        self.obstacle_info: list[ObstacleInfo] = []
        self.cloud_tiles: dict[int, CloudTile] = {}  # geometry id -> the cloud tile it models
        # What matters: an obstacle (or a cloud's tile) farther than the robot's reach plus REACH_MARGIN_M from
        # its base gets no geometry and no pair; no configuration brings it within any d_i the planner accepts.
        self.reach = robot_reach(robot.model, cm)
        self.beyond_reach: list[int] = []  # scene indices of the obstacles left out whole
        for i, o in enumerate(self.obstacles):
            if o.shape.kind == "pointcloud":
                self._add_cloud(i, o, parent)
                continue
            m = se3(o.pose)
            if self._beyond_reach(np.array(m.translation), _shape_radius(o.shape)):
                self.beyond_reach.append(i)
                continue
            gid = self._add_fixed(o.name, collision_geometry(o.shape), m, parent)
            self.obstacle_info.append(ObstacleInfo(i, o.name, gid, np.array(m.rotation), np.array(m.translation),
                                                   local_aabb_half(o.shape), o.shape, o.shape.kind == "box"))

        moving = [k for k in range(self.n_robot_geoms) if parent[k] != 0]
        pairs: list[tuple[int, int, int]] = []  # (geom1, geom2, kind)
        for k in moving:
            for info in self.obstacle_info:
                pairs.append((k, info.geom_id, ROBOT_OBSTACLE))
        if self.payload_geom is not None:
            for info in self.obstacle_info:
                pairs.append((self.payload_geom, info.geom_id, PAYLOAD_OBSTACLE))
            for k in range(self.n_robot_geoms):
                if parent[k] != parent[self.payload_geom]:
                    pairs.append((self.payload_geom, k, PAYLOAD_ROBOT))
        for a, b in robot.self_pairs:
            ia, ib = cm.getGeometryId(a), cm.getGeometryId(b)
            if parent[ia] == 0:  # keep the moving geometry on side 1
                ia, ib = ib, ia
            pairs.append((int(ia), int(ib), SELF))
        # Fixed robot geometry (the base) against obstacles: never changes, only checked for validity.
        self.static_pairs = [(k, info.geom_id) for k in range(self.n_robot_geoms) if parent[k] == 0
                             for info in self.obstacle_info]
        self.n_pairs = len(pairs)
        self.robot_geometry_model = cm  # the robot and the payload, no pairs (coal_pairs measures the pairs)
        self.robot_geometry_data = pin.GeometryData(cm)  # their placements, which coal reads
        self._collision_gdata = pin.GeometryData(cm)  # in_collision's, so that it leaves robot_geometry_data alone
        self._collision_pdata = self.model.createData()
        all_pairs = [(a, b) for a, b, _ in pairs] + self.static_pairs
        self.coal = CoalPairs(geometries=self.geometries, placements=self.geom_placement, parents=np.array(parent),
                              pairs=np.array(all_pairs, dtype=np.int64).reshape(-1, 2), gjk_tolerance=GJK_TOLERANCE,
                              gjk_max_iterations=GJK_MAX_ITERATIONS)
        # A cloud tile's pairs are measured by the compiled narrow phase (coal's octree distance costs ~0.1 ms
        # a pair), a static one once.
        self.cloud_pairs = np.array([k for k, (_, b) in enumerate(all_pairs) if b in self.cloud_tiles], dtype=np.int64)
        self.pair_geoms = np.array([(a, b) for a, b, _ in pairs], dtype=int).reshape(-1, 2)
        self.pair_kind = np.array([k for _, _, k in pairs], dtype=int)
        self.geom_parent = np.array(parent, dtype=int)
        obstacle_of_geom = {info.geom_id: k for k, info in enumerate(self.obstacle_info)}  # world obstacle
        self.pair_obstacle = np.array([obstacle_of_geom.get(b, -1) if k in (ROBOT_OBSTACLE, PAYLOAD_OBSTACLE) else -1
                                       for a, b, k in pairs], dtype=int)
        # The joint carrying each side of a pair (side 2: -1 for an obstacle), for the point Jacobians.
        self.pair_joint1 = self.geom_parent[self.pair_geoms[:, 0]].astype(np.int64)
        self.pair_joint2 = np.where(self.pair_obstacle < 0, self.geom_parent[self.pair_geoms[:, 1]], -1).astype(np.int64)

        # Broad phase: a bounding sphere per moving geometry (in its joint frame), a box per obstacle.
        centres, radii = [], []
        for gid, (geom, m) in enumerate(zip(self.geometries, self.geom_placement)):
            tile = self.cloud_tiles.get(gid)
            c, r = (np.zeros(3), float(np.linalg.norm(tile.half))) if tile is not None else _bounding_sphere(geom)
            centres.append(np.array(m.act(c)))
            radii.append(r)
        self.geom_centre_local = np.array(centres)
        self.geom_radius = np.array(radii)
        self._joint_ids = np.unique(self.geom_parent[self.geom_parent > 0])
        self.pair_names = tuple((self.geom_names[a], self.geom_names[b]) for a, b in self.pair_geoms.tolist())
        # Column mask of each joint's support (njoints, nv): the joints that move a point fixed on its body.
        model = self.model
        self.support_mask = np.zeros((model.njoints, model.nv))
        for j in range(1, model.njoints):
            for s in model.supports[j]:
                if s > 0:
                    self.support_mask[j, model.idx_vs[s]: model.idx_vs[s] + model.nvs[s]] = 1.0
        self.narrow = _NarrowPhase.build(self.geometries, self.geom_placement, self.geom_parent, self.pair_geoms,
                                         self.cloud_tiles)
        self._refresh_obstacle_arrays()

    def _add_fixed(self, name: str, geometry, placement: pin.SE3, parent: list[int]) -> int:
        """A geometry fixed in the world (an obstacle or a cloud's tile): its id."""
        self.geometries.append(geometry)
        self.geom_placement.append(placement)
        self.geom_names.append(name)
        parent.append(0)
        return len(self.geometries) - 1

    def _add_cloud(self, index: int, o: Obstacle, parent: list[int]) -> None:
        """A point cloud's tiles, each a world obstacle: coal's octree of the tile's voxels (the verifier's and
        coal's model) and, for the compiled narrow phase, its voxel blocks (``geometry/cloud.py``)."""
        cloud = load_voxel_cloud(str(o.shape.cloud), float(o.shape.resolution))
        base = se3(o.pose)
        kept = 0
        for t, tile in enumerate(cloud.tiles):
            m = base * pin.SE3(np.eye(3), tile.origin)
            if self._beyond_reach(np.array(m.translation), float(np.linalg.norm(tile.half))):
                continue
            kept += 1
            octree = coal.makeOctree(tile.centres, cloud.resolution)
            gid = self._add_fixed(f"{o.name}#{t}", octree, m, parent)
            self.cloud_tiles[gid] = tile
            self.obstacle_info.append(ObstacleInfo(index, o.name, gid, np.array(m.rotation), np.array(m.translation),
                                                   tile.half, None, False, tile.origin))
        if not kept:
            self.beyond_reach.append(index)

    def _beyond_reach(self, centre: np.ndarray, radius_m: float) -> bool:
        """A body in the ball (``centre``, ``radius_m``) can never come within REACH_MARGIN_M of the robot."""
        if self.reach is None:
            return False
        c, r = self.reach
        return bool(np.linalg.norm(centre - c) - radius_m > r + REACH_MARGIN_M)

    def _refresh_obstacle_arrays(self) -> None:
        self._pinocchio_geometry = None  # pinocchio_geometry(), rebuilt at its next call
        self._static_collision: bool | None = None  # static_collision, recomputed on demand
        self._static_d: np.ndarray | None = None  # every static pair's distance (_static_distances), likewise
        n = len(self.obstacle_info)
        obs_R = np.array([o.rotation for o in self.obstacle_info]).reshape(n, 3, 3)
        obs_t = np.array([o.translation for o in self.obstacle_info]).reshape(n, 3)
        obs_half = np.array([o.half for o in self.obstacle_info]).reshape(n, 3)
        self.obs_rotation, self.obs_translation, self.obs_half = obs_R, obs_t, obs_half  # per obstacle
        self.obs_is_box = np.array([o.is_box for o in self.obstacle_info], dtype=bool)
        # the facets the V_i come from (planner/_facet_kernels: 0 none, a sphere or a cloud's tile; 1 a box; 2
        # another polytope)
        self.obs_facets = np.array([1 if o.is_box else 0 if o.shape is None or o.shape.kind == "sphere" else 2
                                    for o in self.obstacle_info], dtype=np.int64)
        g1, g2 = self.pair_geoms[:, 0], self.pair_geoms[:, 1]
        obs_pairs = np.flatnonzero(self.pair_obstacle >= 0)
        rr_pairs = np.flatnonzero(self.pair_obstacle < 0)
        o = self.pair_obstacle[obs_pairs]
        centres = self.geom_centre_local.copy()  # world centres; rows of fixed geometries never change
        # The vectorised form: every moving sphere centre in one product, every (moving sphere, obstacle box)
        # bound in one product with the obstacles' R side by side.
        moving = np.flatnonzero(self.geom_parent > 0)
        slot = np.full(len(self.geom_parent), -1)
        slot[moving] = np.arange(len(moving))
        self.broad = _BroadPhase(
            centres=centres, obs_pairs=obs_pairs, obs_r=self.geom_radius[g1[obs_pairs]], rr_pairs=rr_pairs,
            rr_g1=g1[rr_pairs], rr_g2=g2[rr_pairs], rr_r=self.geom_radius[g1[rr_pairs]] + self.geom_radius[g2[rr_pairs]],
            moving=moving, moving_joint=self.geom_parent[moving].astype(np.int64),
            local_h=np.hstack([self.geom_centre_local[moving], np.ones((len(moving), 1))]),
            R_side=np.ascontiguousarray(obs_R.transpose(1, 0, 2).reshape(3, 3 * n)),
            RTt=np.einsum("oji,oj->oi", obs_R, obs_t).reshape(3 * n), half_all=obs_half,
            obs_slot=slot[g1[obs_pairs]], obs_o=o)
        bp = self.broad
        # The compiled bounds' arguments after the placements, in their order (_broad_kernel.lower_bounds).
        # the obstacle pairs of moving geometry g are obs_pairs[slot_first[g] + o], o every obstacle in order
        slot_first = np.full(len(moving), -1, dtype=np.int64)
        if len(obs_pairs):
            first = np.flatnonzero(np.r_[True, bp.obs_slot[1:] != bp.obs_slot[:-1]])
            slot_first[bp.obs_slot[first]] = first
        bp.grid, bp.grid_dims, bp.cell_start, bp.cell_obs = _obstacle_grid(obs_t, obs_R, obs_half)
        bp.slot_first = slot_first
        bp.kernel_args = (bp.moving_joint, bp.local_h, obs_R, obs_t, obs_half, bp.obs_pairs, bp.obs_slot, bp.obs_o,
                          bp.obs_r, bp.centres, bp.moving, bp.rr_pairs, bp.rr_g1, bp.rr_g2, bp.rr_r, bp.grid,
                          bp.grid_dims, bp.cell_start, bp.cell_obs, bp.slot_first, self.n_pairs)
        for info in self.obstacle_info:  # the narrow phase places obstacles from the world (joint 0) too
            self.narrow.placement[info.geom_id] = self.geom_placement[info.geom_id].homogeneous
        self._pack()

    def _pack(self) -> None:
        """Lay the compiled proximity call's arrays in two buffers (``packed``, ``_proximity_kernel.SIGNATURE``'s
        order), and hold their views in place of the arrays everywhere (the kernels' tuples, the broad and narrow
        phases, this world): one copy, read and written by every form (the frozen chain keeps its own arrays,
        which nothing writes). Rebuilt with every obstacle move."""
        if self.chain is None:
            self.packed: Packed | None = None
            return
        bp, nw = self.broad, self.narrow
        n_pairs = np.array([bp.kernel_args[-1]], dtype=np.int64)
        arrays = (self.chain.kernel_args + bp.kernel_args[:-1] + (n_pairs,) + nw.kernel_args
                  + (self.pair_joint1, self.pair_joint2, self.support_mask))
        packed = Packed(arrays)
        packed.rebind(self, bp, nw)
        bp.kernel_args = packed.swap(bp.kernel_args)
        nw.kernel_args = packed.swap(nw.kernel_args)
        self.packed = packed

    def set_obstacle_pose(self, name: str, pose: Pose) -> None:
        """Move an obstacle: in place (no structural change, the geometry data stays valid) when it keeps its
        pairs; a rebuild when it comes within or leaves the robot's reach, or is a cloud (whose tiles in reach
        change)."""
        from dataclasses import replace

        index = next((i for i, o in enumerate(self.obstacles) if o.name == name), None)
        if index is None:
            raise KeyError(name)
        obstacle = self.obstacles[index]
        obs = list(self.obstacles)
        obs[index] = replace(obstacle, pose=pose)
        self.obstacles = tuple(obs)
        m = se3(pose)
        if (obstacle.shape.kind == "pointcloud" or index in self.beyond_reach
                or self._beyond_reach(np.array(m.translation), _shape_radius(obstacle.shape))):
            self._build()
            return
        for k, info in enumerate(self.obstacle_info):
            if info.index == index:
                self.geom_placement[info.geom_id] = m
                self.obstacle_info[k] = replace(info, rotation=np.array(m.rotation), translation=np.array(m.translation))
        self._refresh_obstacle_arrays()

    # ------------------------------------------------------------------------------------------ queries
    def update_placements(self, q: np.ndarray, *, jacobians: bool = False) -> np.ndarray:
        """Forward kinematics at ``q``: pinocchio's joint and geometry placements (coal's distance calls read
        them; with ``jacobians``, every joint's world Jacobian ``data.J`` too), and returned, the (njoints, 4, 4)
        world placement of every joint (row 0: the world), computed by the compiled chain kinematics."""
        self.update_pinocchio(q, jacobians=jacobians)
        return self.chain.placements(q) if self.chain is not None else self.joint_placements()

    def update_pinocchio(self, q: np.ndarray, *, jacobians: bool = False) -> None:
        """Pinocchio's joint and geometry placements at ``q`` (with ``jacobians``, ``data.J`` too)."""
        if jacobians:
            self.update_joint_jacobians(q)
        else:
            pin.forwardKinematics(self.model, self.data, q)
        self.update_geometry_placements()

    def update_joint_jacobians(self, q: np.ndarray) -> None:
        """Pinocchio's joint placements and ``data.J`` at ``q``, the geometry placements left as they were (coal
        reads those: ``update_geometry_placements`` before asking it)."""
        pin.computeJointJacobians(self.model, self.data, q)  # runs forward kinematics too

    def update_geometry_placements(self) -> None:
        """The geometry placements at the joint placements of the last kinematics call."""
        pin.updateGeometryPlacements(self.model, self.data, self.robot_geometry_model, self.robot_geometry_data)

    def coal_distance(self, k: int) -> "coal.DistanceResult":
        """Pair ``k``'s distance result by coal at the geometry placements of the last
        ``update_geometry_placements`` (``coal_pairs.CoalPairs.distance``)."""
        return self.coal.distance(k, self.robot_geometry_data)

    def _measure(self, pairs: np.ndarray, H: np.ndarray) -> np.ndarray:
        """Signed distances (m) of the planner's ``pairs`` at the placements of the last ``update_placements``
        (which gave ``H``): a cloud tile's pair by the compiled narrow phase (coal's octree distance costs
        ~0.1 ms a pair), every other pair, and what the compiled phase leaves, by coal."""
        pairs = np.asarray(pairs, dtype=np.int64)
        out = np.full(len(pairs), math.nan)
        cloud = np.isin(pairs, self.cloud_pairs)
        if cloud.any():
            out[cloud] = compiled_distances(self, pairs[cloud], H if self.chain is not None else None)
        for i in np.flatnonzero(np.isnan(out)).tolist():
            out[i] = self.coal_distance(int(pairs[i])).min_distance
        return out

    def distances(self, q: np.ndarray) -> np.ndarray:
        """Signed distance (m) of every pair (the planner's pairs, then the static ones), no broad phase."""
        H = self.update_placements(q)
        return np.concatenate([self._measure(np.arange(self.n_pairs), H), self._static_distances()])

    def distances_below(self, q: np.ndarray, cap_m: float) -> np.ndarray:
        """Per planner pair (``n_pairs``): its signed distance (m) where its broad-phase bound is below
        ``cap_m``, as ``distances`` gives it, elsewhere that bound (no smaller than cap_m, and no larger than
        the distance): what a rule capped at ``cap_m`` needs, in time that follows the pairs near the robot."""
        H = self.update_placements(q)
        broad_kernel, _ = _kernels()
        out = np.array(broad_kernel.lower_bounds(H, *self.broad.kernel_args) if broad_kernel is not None
                       else lower_bounds_numpy(self, H), dtype=float)
        near = np.flatnonzero(out < cap_m)
        out[near] = self._measure(near, H)
        return out

    def pair_label(self, k: int) -> str:
        """'geometry / geometry' of pair ``k`` (the planner's pairs, then the static ones)."""
        a, b = self.coal.pairs[k].tolist()
        return f"{self.geom_names[a]} / {self.geom_names[b]}"

    def clearance(self, q: np.ndarray) -> tuple[float, str]:
        """Smallest signed distance (m) over all pairs and the pair's names: the planner's pairs in the order of
        their broad-phase bounds, each measured (coal; a cloud's by the compiled narrow phase) until the next
        bound is no lower than the best so far (or, inside a penetration, until the bounds are no longer
        negative: a bound holds for separated shapes only), then the static pairs (measured once)."""
        H = self.update_placements(q)
        best, k_best = math.inf, -1
        if self.n_pairs:
            broad_kernel, _ = _kernels()
            if broad_kernel is None:  # without the compiled bounds: every pair
                d = self.distances(q)
                k = int(np.argmin(d))
                return float(d[k]), self.pair_label(k)
            lower = broad_kernel.lower_bounds(H, *self.broad.kernel_args)
            # The pairs in the order of their bounds, taken in prefixes (the bounds below r, r growing) so that
            # thousands of far pairs are never sorted: once the best is below r, no pair beyond r can beat it.
            r, at, top = CLEARANCE_FIRST_M, 0, float(lower[np.isfinite(lower)].max(initial=-math.inf))
            while True:
                near = np.flatnonzero(lower < r)
                order = near[np.argsort(lower[near], kind="stable")].tolist()
                for k in order[at:]:
                    if lower[k] >= max(best, 0.0):
                        break
                    d = float(self._measure(np.array([k]), H)[0])
                    if d < best or (d == best and k < k_best):
                        best, k_best = d, k
                    at += 1
                else:
                    if best >= r and r <= top:
                        r *= 4.0
                        continue
                break
        if self.static_pairs:
            static = self._static_distances()
            j = int(np.argmin(static))
            if static[j] < best:
                best, k_best = float(static[j]), self.n_pairs + j
        if k_best < 0:
            return float("inf"), ""
        return best, self.pair_label(k_best)

    def _static_distances(self) -> np.ndarray:
        """The static pairs' signed distances (m), measured once until an obstacle moves (both sides are fixed:
        coal places them at their own placements)."""
        if self._static_d is None:
            gd = self.robot_geometry_data
            self._static_d = np.array([self.coal.distance(k, gd).min_distance
                                       for k in range(self.n_pairs, self.n_pairs + len(self.static_pairs))])
        return self._static_d

    def in_collision(self, q: np.ndarray) -> bool:
        """Any pair in collision at ``q`` (the planner's pairs and the static ones), in time sublinear in the
        obstacles. Compiled (``_proximity_kernel.contact``): the pairs whose broad-phase bound is below 1 µm,
        then GJK on them, which certifies a pair clear, or in contact (closer than 1 nm or intersecting: the
        conservative side of coal's zero). The pairs GJK cannot decide (a shape it does not know, no
        convergence) go to coal's test; without numba, every candidate does (``coal_in_collision``). The answer
        of ``pin.computeCollisions`` over the whole world (``pinocchio_geometry``) but within 1 nm. This check runs 4 times per graph cell, in every segment check and as RRTConnect's validity
        checker. It leaves ``data`` and ``robot_geometry_data`` alone."""
        if self.static_collision():
            return True
        if not self.n_pairs:
            return False
        _, _, proximity_kernel = _kernels(proximity=True)
        if proximity_kernel is not None and self.packed is not None:
            qc = writable(np.ascontiguousarray(q, dtype=float))
            state = proximity_kernel.contact_packed(qc, self.packed.F, self.packed.I)
            if state != proximity_kernel.UNKNOWN:
                return state == proximity_kernel.BLOCKED
            undecided = proximity_kernel.undecided_packed(qc, self.packed.F, self.packed.I)
            pin.forwardKinematics(self.model, self._collision_pdata, q)
            return self._coal_collides(undecided)
        return self.coal_in_collision(q)

    def coal_in_collision(self, q: np.ndarray) -> bool:
        """``in_collision`` by coal's test on every pair the broad phase leaves (its bound below 1 µm), the
        planner's pairs only (``static_collision`` has the others): the reference of the compiled test, and
        its fallback. It leaves ``data`` and ``robot_geometry_data`` alone."""
        broad_kernel, _ = _kernels()
        data = self._collision_pdata
        pin.forwardKinematics(self.model, data, q)
        H = np.array([data.oMi[j].homogeneous for j in range(self.model.njoints)])
        cand = (broad_kernel.candidates(H, *self.broad.kernel_args, CONTACT_CLEAR_M) if broad_kernel is not None
                else np.flatnonzero(lower_bounds_numpy(self, H) < CONTACT_CLEAR_M))
        return self._coal_collides(cand)

    def _coal_collides(self, pairs: np.ndarray) -> bool:
        """Any of the planner's ``pairs`` in collision by coal's test, at the joint placements of in_collision's
        own pinocchio data (after its forward kinematics)."""
        if not len(pairs):
            return False
        data, gd = self._collision_pdata, self._collision_gdata
        pin.updateGeometryPlacements(self.model, data, self.robot_geometry_model, gd)
        collide = self.coal.collide
        return any(collide(k, gd) for k in pairs.tolist())

    def static_collision(self) -> bool:
        """A fixed robot geometry (the base) in collision with an obstacle, by coal: the pairs ``in_collision``
        checks beyond the planner's (``static_pairs``), the same at every configuration; the answer is kept
        until an obstacle moves."""
        if self._static_collision is None:
            gd = self.robot_geometry_data
            self._static_collision = any(self.coal.collide(k, gd)
                                         for k in range(self.n_pairs, self.n_pairs + len(self.static_pairs)))
        return self._static_collision

    def pinocchio_geometry(self) -> tuple[pin.GeometryModel, pin.GeometryData]:
        """The whole world as one pinocchio geometry model (the robot, the payload, every obstacle in reach as
        a ``GeometryObject`` at its geometry id, every pair at its pair index, the planner's then the static
        ones) and its data: what peers built on pinocchio take (pyroboplan, roboplan's URDF), and a reference
        for tests. Built at the first call, after every obstacle move; its cost grows as the cube of the
        obstacle count (pinocchio resizes its pair table at each object), which the world itself never pays."""
        if self._pinocchio_geometry is None:
            gm = pin.GeometryModel()
            for g in self.robot_geometry_model.geometryObjects:
                gm.addGeometryObject(g.copy())
            for gid in range(len(gm.geometryObjects), len(self.geometries)):
                gm.addGeometryObject(pin.GeometryObject(self.geom_names[gid], 0, self.geom_placement[gid],
                                                        self.geometries[gid]))
            for a, b in self.coal.pairs.tolist():
                gm.addCollisionPair(pin.CollisionPair(a, b))
            gd = pin.GeometryData(gm)
            for req in gd.distanceRequests:
                req.gjk_tolerance = GJK_TOLERANCE
                req.gjk_max_iterations = GJK_MAX_ITERATIONS
            self._pinocchio_geometry = (gm, gd)
        return self._pinocchio_geometry

    def ee_pose(self, q: np.ndarray) -> pin.SE3:
        pin.forwardKinematics(self.model, self.data, q)  # the end-effector frame alone, not every frame
        return pin.SE3(pin.updateFramePlacement(self.model, self.data, self.robot.ee_frame_id))

    def ee_position(self, q: np.ndarray) -> np.ndarray:
        """World position (m) of the end-effector frame at ``q`` (the compiled chain kinematics when the arm is
        a chain; it does not touch pinocchio's data)."""
        if self._ee_ik is not None:
            return self._ee_ik.position(q)
        return np.array(self.ee_pose(q).translation)

    def joint_placements(self) -> np.ndarray:
        """(njoints, 4, 4) world placements of every joint after the last kinematics call on ``data`` (row 0: the
        world): one SE3 read per joint (``update_placements`` returns the same array without them)."""
        oMi = self.data.oMi
        return np.array([oMi[j].homogeneous for j in range(self.model.njoints)])

    def joint_origins(self) -> np.ndarray:
        """World positions (m) of every joint after the last kinematics call, row 0 the world."""
        return np.array([self.data.oMi[j].translation for j in range(self.model.njoints)])


@dataclass
class _BroadPhase:
    """Precomputed index arrays of the numpy broad phase (see ``proximity.broad_phase``)."""

    centres: np.ndarray  # (G, 3) scratch: world centres of every geometry's bounding sphere
    obs_pairs: np.ndarray
    obs_r: np.ndarray
    rr_pairs: np.ndarray
    rr_g1: np.ndarray
    rr_g2: np.ndarray
    rr_r: np.ndarray
    moving: np.ndarray  # (Gm,) moving geometry ids
    moving_joint: np.ndarray  # (Gm,) the joint carrying each moving geometry
    local_h: np.ndarray  # (Gm, 4) homogeneous sphere centres in their joint frames
    R_side: np.ndarray  # (3, 3 O): the obstacles' rotations side by side, c @ R_side = every R_o^T c
    RTt: np.ndarray  # (3 O,): every R_o^T t_o
    half_all: np.ndarray  # (O, 3) obstacle half extents
    obs_slot: np.ndarray  # (P_obs,) row among the moving geometries of each obstacle pair's side 1
    obs_o: np.ndarray  # (P_obs,) obstacle of each obstacle pair
    grid: np.ndarray = None  # (4,) the obstacle grid's low corner (m) and cell edge (m) (_obstacle_grid)
    grid_dims: np.ndarray = None  # (3,) its cells per axis; zeros: no grid (few obstacles)
    cell_start: np.ndarray = None  # (C + 1,) cell c holds obstacles cell_obs[cell_start[c]:cell_start[c + 1]]
    cell_obs: np.ndarray = None
    slot_first: np.ndarray = None  # (Gm,) the first obstacle pair of each moving geometry, -1 for none
    kernel_args: tuple = ()  # the arguments of _broad_kernel.lower_bounds / candidates after H (set by World)


@dataclass
class _NarrowPhase:
    """The shapes of the compiled narrow phase (``_gjk_kernel``), laid out once per world: per geometry its
    kind (a hull's vertex list, a box, or another shape left to coal), its placement in its joint's frame (an
    obstacle's: in the world), a box's half extents, a hull's vertices and their adjacency (from coal's hull)."""

    joint: np.ndarray  # (G,) the joint carrying each geometry (0: the world)
    placement: np.ndarray  # (G, 4, 4) each geometry in its joint's frame
    kind: np.ndarray  # (G,) _gjk_kernel.POINTS, BOX, CYLINDER, SPHERE or OTHER
    half: np.ndarray  # (G, 3) box half extents; cylinder radius, half length; sphere radius (m)
    verts: np.ndarray  # (V, 3) every hull's vertices in its geometry's frame, m
    nb_off: np.ndarray  # (V + 1,) each vertex's neighbours are nbrs[nb_off[v]:nb_off[v + 1]]
    nbrs: np.ndarray
    vert_off: np.ndarray  # (G,) a hull's first vertex in verts
    vert_cnt: np.ndarray  # (G,) its vertex count (a cloud tile: vert_off its first block, this its block count)
    dop: np.ndarray  # (G, 26) each geometry's support value (m) along _shape_kinds.DOP_DIRECTIONS, its frame (a
    # cloud tile: its box's half extents in the first three)
    box: np.ndarray  # (K, 6) every cloud tile's boxes: centre and half extents in the tile's frame, m
    block: np.ndarray  # (B, 4) the boxes' blocks: centre (tile frame, m), radius of a sphere holding its boxes
    block_start: np.ndarray  # (B + 1,) the boxes of block b are box[block_start[b]:block_start[b + 1]]
    kernel_args: tuple = ()  # the arguments of _gjk_kernel.candidates_distances after H and the candidates

    @classmethod
    def build(cls, geometries: list, placements: list[pin.SE3], parents: np.ndarray, pair_geoms: np.ndarray,
              cloud_tiles: dict[int, CloudTile] | None = None) -> "_NarrowPhase":
        from workbench.collision import _shape_kinds as shape_kinds

        kinds, halves, offs, cnts, verts, nbl = [], [], [], [], [], []
        # every cloud tile's boxes, tile after tile, and their blocks (ranges into the boxes)
        blocks, starts, cloud_boxes = [np.zeros((0, 4))], [np.zeros(1, np.int64)], [np.zeros((0, 6))]
        n_verts = n_blocks = n_cloud = 0
        for gid, geom in enumerate(geometries):
            name = type(geom).__name__
            tile = (cloud_tiles or {}).get(gid)
            if tile is not None:  # its boxes (the union of its cubes) and their blocks
                kinds.append(shape_kinds.CLOUD)
                halves.append(np.zeros(3))
                offs.append(n_blocks)
                cnts.append(len(tile.block_centre))
                cloud_boxes.append(tile.boxes)
                blocks.append(tile.block_centre)
                starts.append(n_cloud + tile.block_start[1:])
                n_cloud += len(tile.boxes)
                n_blocks += len(tile.block_centre)
                continue
            pts = np.asarray(geom.points()) if hasattr(geom, "points") and hasattr(geom, "neighbors") else None
            nb = [[int(j) for j in geom.neighbors(i)] for i in range(len(pts))] if pts is not None else []
            if name in ("Box", "Cylinder", "Sphere"):
                if name == "Box":
                    kinds.append(shape_kinds.BOX)
                    halves.append(np.array(geom.halfSide, dtype=float))
                elif name == "Cylinder":
                    kinds.append(shape_kinds.CYLINDER)
                    halves.append(np.array([geom.radius, geom.halfLength, 0.0]))
                else:
                    kinds.append(shape_kinds.SPHERE)
                    halves.append(np.array([geom.radius, 0.0, 0.0]))
                offs.append(0)
                cnts.append(0)
            elif pts is not None and len(pts) >= 1 and _climbable(nb, shape_kinds.SCAN_VERTICES):
                kinds.append(shape_kinds.POINTS)
                halves.append(np.zeros(3))
                offs.append(n_verts)
                cnts.append(len(pts))
                verts.append(pts)
                nbl.extend([n_verts + j for j in x] for x in nb)
                n_verts += len(pts)
            else:  # capsules, cones, meshes that are not hulls (or hulls without an adjacency): coal
                kinds.append(shape_kinds.OTHER)
                halves.append(np.zeros(3))
                offs.append(0)
                cnts.append(0)
        dirs = np.array(shape_kinds.DOP_DIRECTIONS)
        dop = np.zeros((len(kinds), len(dirs)))
        hulls = iter(verts)  # one vertex list per POINTS geometry, in order
        for gid, (kind, half) in enumerate(zip(kinds, halves)):
            if kind == shape_kinds.POINTS:
                dop[gid] = (next(hulls) @ dirs.T).max(axis=0)
            elif kind == shape_kinds.BOX:
                dop[gid] = np.abs(dirs) @ half
            elif kind == shape_kinds.SPHERE:
                dop[gid] = half[0]
            elif kind == shape_kinds.CYLINDER:
                dop[gid] = half[0] * np.hypot(dirs[:, 0], dirs[:, 1]) + half[1] * np.abs(dirs[:, 2])
            elif kind == shape_kinds.OTHER:
                dop[gid] = np.inf
            elif kind == shape_kinds.CLOUD:  # a tile: its box's half extents about its origin
                dop[gid, :3] = cloud_tiles[gid].half
        narrow = cls(joint=np.asarray(parents, dtype=np.int64).copy(),
                     placement=np.array([m.homogeneous for m in placements]).reshape(-1, 4, 4),
                     kind=np.array(kinds, dtype=np.int64), half=np.array(halves).reshape(-1, 3),
                     verts=np.concatenate(verts) if verts else np.zeros((0, 3)),
                     nb_off=np.cumsum([0] + [len(x) for x in nbl]).astype(np.int64),
                     nbrs=np.array([j for x in nbl for j in x], dtype=np.int64),
                     vert_off=np.array(offs, dtype=np.int64), vert_cnt=np.array(cnts, dtype=np.int64),
                     dop=dop, box=np.ascontiguousarray(np.concatenate(cloud_boxes)),
                     block=np.ascontiguousarray(np.concatenate(blocks)),
                     block_start=np.concatenate(starts).astype(np.int64))
        narrow.kernel_args = (np.ascontiguousarray(pair_geoms[:, 0], dtype=np.int64),
                              np.ascontiguousarray(pair_geoms[:, 1], dtype=np.int64), narrow.joint, narrow.placement,
                              narrow.kind, narrow.half, narrow.verts, narrow.nb_off, narrow.nbrs, narrow.vert_off,
                              narrow.vert_cnt, narrow.dop, narrow.box, narrow.block, narrow.block_start)
        return narrow


GRID_FROM_OBSTACLES = 64  # the broad phase's obstacle grid from this many obstacles (below, a loop over all)
GRID_CELL_M = 0.25  # its cell edge, m (larger when the obstacles span more than 64 cells along an axis)


def _obstacle_grid(obs_t: np.ndarray, obs_R: np.ndarray, obs_half: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A uniform grid of the obstacles' world boxes (each in every cell its box overlaps), for
    ``_broad_kernel.candidates``: (low corner and cell edge m, cells per axis, CSR cell starts, obstacle ids).
    Zero cells below GRID_FROM_OBSTACLES obstacles."""
    n = len(obs_t)
    if n < GRID_FROM_OBSTACLES:
        return np.zeros(4), np.zeros(3, np.int64), np.zeros(1, np.int64), np.zeros(0, np.int64)
    hw = np.einsum("oij,oj->oi", np.abs(obs_R), obs_half)  # world box half extents, m
    lo, hi = obs_t - hw, obs_t + hw
    corner = lo.min(axis=0)
    extent = hi.max(axis=0) - corner
    cell = max(GRID_CELL_M, float(extent.max()) / 64)
    dims = np.maximum(1, np.ceil(extent / cell).astype(np.int64))
    i0 = np.clip(np.floor((lo - corner) / cell).astype(np.int64), 0, dims - 1)
    i1 = np.clip(np.floor((hi - corner) / cell).astype(np.int64), 0, dims - 1)
    # every (obstacle, cell of its box) in obstacle order, x slowest and z fastest within one obstacle
    span = i1 - i0 + 1  # (n, 3) cells per axis of each box
    count = span.prod(axis=1)
    owners_a = np.repeat(np.arange(n, dtype=np.int64), count)
    local = np.arange(int(count.sum()), dtype=np.int64) - np.repeat(np.cumsum(count) - count, count)
    sy, sz = span[owners_a, 1], span[owners_a, 2]
    ijk = i0[owners_a] + np.stack([local // (sy * sz), (local // sz) % sy, local % sz], axis=1)
    cells_a = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]
    order = np.argsort(cells_a, kind="stable")
    start = np.zeros(int(np.prod(dims)) + 1, dtype=np.int64)
    np.add.at(start, cells_a + 1, 1)
    return (np.array([*corner, cell]), dims, np.cumsum(start).astype(np.int64),
            np.ascontiguousarray(owners_a[order]))


def lower_bounds_numpy(world: "World", H: np.ndarray) -> np.ndarray:
    """The numpy form of ``pair_lower_bounds`` (the reference of the compiled one), from every joint's placement
    ``H`` (njoints, 4, 4)."""
    bp = world.broad
    c = np.einsum("gij,gj->gi", H[bp.moving_joint, :3], bp.local_h)  # (Gm, 3) world sphere centres
    lower = np.full(world.n_pairs, np.inf)
    if len(bp.obs_pairs):
        local = (c @ bp.R_side - bp.RTt).reshape(len(c), -1, 3)  # (Gm, O, 3): each centre in each box frame
        outside = np.maximum(np.abs(local) - bp.half_all, 0.0)
        d2 = np.einsum("goi,goi->go", outside, outside)
        lower[bp.obs_pairs] = np.sqrt(d2[bp.obs_slot, bp.obs_o]) - bp.obs_r
    if len(bp.rr_pairs):
        centres = bp.centres  # static rows (the base) stay as written at build time
        centres[bp.moving] = c
        diff = centres[bp.rr_g1] - centres[bp.rr_g2]
        lower[bp.rr_pairs] = np.sqrt(np.einsum("ni,ni->n", diff, diff)) - bp.rr_r
    return lower


_KERNELS: dict[bool, tuple] = {}  # _kernels' answers, looked up once (the lookup costs 6 µs)


def _kernels(*, proximity: bool = False):
    """(the compiled broad phase, the compiled narrow phase[, the compiled proximity call]), or Nones without
    numba."""
    found = _KERNELS.get(proximity)
    if found is None:
        from workbench._numba import kernel_modules

        names = ("workbench.collision._broad_kernel", "workbench.collision._gjk_kernel")
        found = _KERNELS[proximity] = kernel_modules(
            *names, *(("workbench.collision._proximity_kernel",) if proximity else ()))
    return found


def compiled_distances(world: World, pairs: np.ndarray, H: np.ndarray | None) -> np.ndarray:
    """Signed distances (m) of the world pairs ``pairs`` (increasing) at the joint placements ``H``, by the
    compiled narrow phase without a distance limit; NaN where it leaves a pair to coal (or everywhere without
    numba, H None)."""
    d = np.full(len(pairs), np.nan)
    _, gjk_kernel = _kernels()
    if gjk_kernel is None or H is None:
        return d
    keep, dist, _, _, _ = gjk_kernel.candidates_distances(H, np.ascontiguousarray(pairs, dtype=np.int64),
                                                         *world.narrow.kernel_args, np.inf)
    d[np.searchsorted(pairs, keep)] = dist  # keep is in the order of pairs
    return d


def _shape_radius(shape: Shape) -> float:
    """Radius (m) of a ball about the shape's origin that holds it."""
    if shape.kind == "mesh":
        from workbench.geometry.shapes import _mesh_hull_points

        return float(np.linalg.norm(_mesh_hull_points(shape.mesh, tuple(shape.scale)), axis=1).max())
    return shape.bounding_radius()


def _climbable(neighbours: list[list[int]], scan_vertices: int) -> bool:
    """A hull the kernel may climb: small enough to be scanned whole, or every vertex with at least 3
    neighbours in a symmetric adjacency (a vertex without them would stop the climb short of the furthest
    vertex, and GJK would then over-estimate the distance)."""
    n_points = len(neighbours)
    if n_points <= scan_vertices:
        return True
    nbrs = [set(x) for x in neighbours]
    return all(len(nb) >= 3 and all(0 <= j < n_points and i in nbrs[j] for j in nb) for i, nb in enumerate(nbrs))
