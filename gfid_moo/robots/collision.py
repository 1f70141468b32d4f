"""Self-collision and floor contact of a URDF robot: Pinocchio's GeometryModel, checked by coal.

The URDF's collision meshes (read through Pinocchio's assimp; STL for the UR5 and the Panda) and the pairs
to check: every pair of geometries on different joints less the SRDF's disabled pairs where example-robot-data
ships an SRDF (SRDF_FILES), else less the pairs MoveIt's setup assistant would disable (adjacent links, links in
contact at q = 0, and links never or nearly always in contact at random configurations). The floor is the half-space below z = floor_z_m of the URDF's root frame. A pair whose
distance does not change with q is left out (a link turning about a vertical first axis never reaches the floor;
the UR5's ee_link box keeps 19.8 mm from wrist_2 however its wrist turns).
Two checks: `margins`, the least over the pairs of the signed distance between the meshes' convex hulls (graded,
and never more than the meshes' distance: a hull holds its mesh) less the pair's clearance (none for a pair whose
hulls stay within 5 cm at nearly every configuration), for the planner's constraints; and `collides`,
exact: the meshes themselves for pairs of links, their hulls against the floor (a mesh meets a half-space exactly
when its convex hull does, and mesh against half-space is ten times slower in coal).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from gfid_moo.robots.joints import JointMap
from gfid_moo.robots.robot import RobotError
from gfid_moo.robots.urdf import EXAMPLE_ROBOT_DATA, EXAMPLE_ROBOTS, example_robot_path

SRDF_FILES = {"ur5": "ur_description/srdf/ur5.srdf", "panda": "panda_description/srdf/panda.srdf"}
FLOOR = "floor"
MOVEIT_SAMPLES = 1000  # random configurations telling the pairs that never or always touch (no SRDF)
ALWAYS_SHARE = 0.95
TYPICAL_SAMPLES = 64  # random configurations telling the pairs whose distance never changes or is always small
FIXED_TOL_M = 1e-6
CLOSE_SHARE, CLOSE_M = 0.9, 0.05


@dataclass(frozen=True, eq=False)
class CollisionModel:
    """The geometry of one robot: meshes (pairs of links) and hulls against the floor for the exact check, convex
    hulls for distances, the pairs checked (names "a | b") and where they come from."""

    model: pin.Model
    meshes: pin.GeometryModel
    floor: pin.GeometryModel
    hulls: pin.GeometryModel
    joint_map: JointMap
    pairs: tuple[str, ...]
    source: str
    typical: np.ndarray  # (TYPICAL_SAMPLES, pairs) hull distances at random configurations

    @property
    def n_pairs(self) -> int:
        return len(self.pairs)

    def _configurations(self, q) -> np.ndarray:
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if q.shape[1] != self.model.nv:
            raise RobotError(f"q must have shape (K, {self.model.nv}), got {q.shape}")
        return self.joint_map.configuration(q)

    def pair_clearances(self, clearance_m: float) -> np.ndarray:
        """(pairs,) the clearance each pair of hulls keeps: clearance_m, or 0 for a pair whose hulls stay within
        CLOSE_M at CLOSE_SHARE of TYPICAL_SAMPLES random configurations (links close by construction, e.g. two joints
        apart with no SRDF to disable them: their meshes may still not touch)."""
        close = np.quantile(self.typical, CLOSE_SHARE, axis=0) < CLOSE_M if self.typical.size else np.zeros(0, bool)
        return np.where(close, 0.0, float(clearance_m))

    def margins(self, q, clearance_m: float) -> np.ndarray:
        """(K,) the least over the pairs of (distance between convex hulls - the pair's clearance) [m] at each q
        (K, p) where it is negative, else 0: a collision check with the clearances as coal's security margins (half
        the time of distances) finds the configurations to measure."""
        configurations = self._configurations(q)
        out = np.zeros(len(configurations))
        data = self.model.createData()
        for hulls, clearance in self._split(clearance_m):
            checked, measured = pin.GeometryData(hulls), pin.GeometryData(hulls)
            for request in checked.collisionRequests:
                request.security_margin = clearance
            results = measured.distanceResults
            for k, c in enumerate(configurations):
                if pin.computeCollisions(self.model, data, hulls, checked, c, True):
                    least = results[pin.computeDistances(self.model, data, hulls, measured, c)].min_distance
                    out[k] = min(out[k], least - clearance)
        return out

    def _split(self, clearance_m: float) -> list[tuple[pin.GeometryModel, float]]:
        """(hull model, clearance) for the pairs that keep clearance_m and for those that keep 0 (pair_clearances)."""
        cache = self.__dict__.setdefault("_split_cache", {})
        if clearance_m not in cache:
            wanted = self.pair_clearances(clearance_m)
            parts = []
            for clearance in np.unique(wanted):
                hulls = self.hulls.copy()
                hulls.removeAllCollisionPairs()
                for pair, c in zip(self.hulls.collisionPairs, wanted):
                    if c == clearance:
                        hulls.addCollisionPair(pin.CollisionPair(pair.first, pair.second))
                parts.append((hulls, float(clearance)))
            cache[clearance_m] = parts
        return cache[clearance_m]

    def distances(self, q) -> np.ndarray:
        """(K,) the smallest signed distance [m] over the pairs between convex hulls at each q (K, p); < 0 is
        penetration; inf without pairs."""
        configurations = self._configurations(q)
        if not self.pairs:
            return np.full(len(configurations), np.inf)
        data, geometry = self.model.createData(), pin.GeometryData(self.hulls)
        results = geometry.distanceResults
        return np.array([results[pin.computeDistances(self.model, data, self.hulls, geometry, c)].min_distance
                         for c in configurations])

    def collides(self, q) -> np.ndarray:
        """(K,) True where the meshes of a pair touch at q (K, p)."""
        configurations = self._configurations(q)
        out = np.zeros(len(configurations), dtype=bool)
        data = self.model.createData()
        for geometry_model in (self.meshes, self.floor):
            if not geometry_model.collisionPairs:
                continue
            geometry = pin.GeometryData(geometry_model)
            for k, configuration in enumerate(configurations):
                out[k] = out[k] or pin.computeCollisions(self.model, data, geometry_model, geometry, configuration, True)
        return out

    def closest_pairs(self, q, clearance_m: float = 0.0) -> list[str]:
        """Per configuration q (K, p), the pair of least margin (hull distance less its clearance)."""
        data, geometry = self.model.createData(), pin.GeometryData(self.hulls)
        wanted = self.pair_clearances(clearance_m)
        found = []
        for c in self._configurations(q):
            pin.computeDistances(self.model, data, self.hulls, geometry, c)
            found.append(self.pairs[int(np.argmin([r.min_distance for r in geometry.distanceResults] - wanted))])
        return found

    def touching_pairs(self, q) -> list[str]:
        """The pairs that touch at one configuration q (p,)."""
        data, found = self.model.createData(), []
        for geometry_model in (self.meshes, self.floor):
            geometry = pin.GeometryData(geometry_model)
            pin.computeCollisions(self.model, data, geometry_model, geometry, self._configurations(q)[0], False)
            found += [_names(geometry_model, pair) for pair, result in
                      zip(geometry_model.collisionPairs, geometry.collisionResults) if result.isCollision()]
        return found


def _source(spec: str) -> tuple[Path, tuple[str, ...], Path | None]:
    """(URDF file, joints locked, SRDF file or None) of an example robot's name or a URDF file."""
    if spec in EXAMPLE_ROBOTS:
        srdf = EXAMPLE_ROBOT_DATA / SRDF_FILES[spec] if spec in SRDF_FILES else None
        return example_robot_path(spec), tuple(EXAMPLE_ROBOTS[spec][1]), srdf
    path = Path(spec)
    if not path.is_file():
        raise RobotError(f"{spec}: the collision check needs the robot's URDF (an example robot's name or a .urdf "
                         "file)")
    return path, (), None


def _hulls(meshes: pin.GeometryModel) -> pin.GeometryModel:
    hulls = meshes.copy()
    for geometry in hulls.geometryObjects:
        if isinstance(geometry.geometry, coal.BVHModelBase):
            geometry.geometry.buildConvexHull(True, "Qt")
            geometry.geometry = geometry.geometry.convex
    return hulls


def _names(geometry: pin.GeometryModel, pair) -> str:
    return f"{geometry.geometryObjects[pair.first].name} | {geometry.geometryObjects[pair.second].name}"


def collision_model(spec: str, q_lower, q_upper, floor_z_m: float | None = 0.0) -> CollisionModel:
    """The CollisionModel of robot `spec` (an example robot's name or a URDF file) with the floor at floor_z_m
    (None: no floor); q_lower, q_upper (p,) the range the floor's pairs are told in. RobotError naming the URDF if
    its collision meshes cannot be read."""
    path, locked, srdf = _source(spec)
    dirs = [str(EXAMPLE_ROBOT_DATA.parents[1]), str(path.parent), str(path.parent.parent)]
    model = pin.buildModelFromUrdf(str(path))
    try:
        meshes = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.COLLISION, package_dirs=dirs)
    except Exception as err:  # Pinocchio's mesh loader raises RuntimeError/ValueError with the file's name
        raise RobotError(f"{path}: cannot read the collision meshes: {str(err).strip() or type(err).__name__}") from err
    if locked:
        model, meshes = pin.buildReducedModel(model, meshes, [model.getJointId(n) for n in locked], pin.neutral(model))
    joint_map = JointMap.of(model)
    meshes.addAllCollisionPairs()
    if srdf is not None:
        pin.removeCollisionPairs(model, meshes, str(srdf))
        source = f"SRDF {srdf.name}"
    else:
        _drop_pairs_as_moveit(model, joint_map, meshes, q_lower, q_upper)
        source = (f"no SRDF: every pair but adjacent links, those touching at q = 0 and those touching in none or "
                  f"all but {100 * (1 - ALWAYS_SHARE):g} % of {MOVEIT_SAMPLES} random configurations")
    hulls = _hulls(meshes)
    floor = hulls.copy()
    floor.removeAllCollisionPairs()
    if floor_z_m is not None and meshes.ngeoms:
        _add_floor(hulls, floor, float(floor_z_m))
        source += f"; floor z = {floor_z_m:g} m"
    typical = _drop_fixed_pairs(model, joint_map, (meshes, floor), hulls, q_lower, q_upper)
    pairs = tuple(_names(hulls, pair) for pair in hulls.collisionPairs)
    return CollisionModel(model, meshes, floor, hulls, joint_map, pairs, source, typical)


def _drop_pairs_as_moveit(model, joint_map, meshes, q_lower, q_upper) -> None:
    """The pairs MoveIt's setup assistant disables when it writes an SRDF: adjacent links, links touching at q = 0
    (clipped into the range; "Default"), and pairs touching in no ("Never") or nearly every ("Always") one of
    MOVEIT_SAMPLES random configurations."""
    data, geometry = model.createData(), pin.GeometryData(meshes)
    rest = joint_map.configuration(np.clip(np.zeros(model.nv), q_lower, q_upper))
    pin.computeCollisions(model, data, meshes, geometry, rest, False)
    touching_at_rest = np.array([r.isCollision() for r in geometry.collisionResults], dtype=bool)
    counts = np.zeros(len(touching_at_rest))
    for q in np.random.default_rng(0).uniform(q_lower, q_upper, size=(MOVEIT_SAMPLES, model.nv)):
        pin.computeCollisions(model, data, meshes, geometry, joint_map.configuration(q), False)
        counts += [r.isCollision() for r in geometry.collisionResults]
    objects = meshes.geometryObjects
    drop = []
    for pair, rest_touch, count in zip(meshes.collisionPairs, touching_at_rest, counts):
        a, b = objects[pair.first].parentJoint, objects[pair.second].parentJoint
        adjacent = model.parents[a] == b or model.parents[b] == a
        if adjacent or rest_touch or count == 0 or count >= ALWAYS_SHARE * MOVEIT_SAMPLES:
            drop.append(pin.CollisionPair(pair.first, pair.second))
    for pair in drop:
        meshes.removeCollisionPair(pair)


def _add_floor(hulls, floor, floor_z_m) -> None:
    """The floor in the hull models, paired in `floor` with every geometry."""
    n = hulls.ngeoms
    for geometry in (hulls, floor):
        plane = pin.GeometryObject(FLOOR, 0, pin.SE3.Identity(), coal.Halfspace(np.array([0.0, 0.0, 1.0]), floor_z_m))
        geometry.addGeometryObject(plane)
    for g in range(n):
        floor.addCollisionPair(pin.CollisionPair(g, n))


def _drop_fixed_pairs(model, joint_map, checked, hulls, q_lower, q_upper) -> np.ndarray:
    """Leaves out of the `checked` geometry models (which share the hulls' geometry indices) the pairs whose hull
    distance is the same at TYPICAL_SAMPLES random configurations; `hulls` gets the pairs that remain. Returns their
    hull distances there (TYPICAL_SAMPLES, pairs)."""
    hulls.removeAllCollisionPairs()
    for geometry_model in checked:
        for pair in geometry_model.collisionPairs:
            hulls.addCollisionPair(pin.CollisionPair(pair.first, pair.second))
    data, geometry = model.createData(), pin.GeometryData(hulls)
    rng = np.random.default_rng(0)
    distances = []
    for q in rng.uniform(q_lower, q_upper, size=(TYPICAL_SAMPLES, model.nv)):
        pin.computeDistances(model, data, hulls, geometry, joint_map.configuration(q))
        distances.append([r.min_distance for r in geometry.distanceResults])
    distances = np.array(distances).reshape(TYPICAL_SAMPLES, -1)
    fixed = np.ptp(distances, axis=0) <= FIXED_TOL_M
    for pair in [pin.CollisionPair(p.first, p.second) for p, drop in zip(hulls.collisionPairs, fixed) if drop]:
        for geometry_model in checked + (hulls,):
            if pair.second < geometry_model.ngeoms and geometry_model.existCollisionPair(pair):
                geometry_model.removeCollisionPair(pair)
    return distances[:, ~fixed]
