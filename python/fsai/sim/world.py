"""The pybullet world: a ground plane, one rigid body per cone and the car's body.

The world frame is the track frame (x forward of the start, y left, z up, ground at z = 0).
Each cone is a dynamic body of its true shape (square base plate plus truncated-cone body,
the geometry of ``fsai.cones.SMALL_CONE`` / ``LARGE_CONE``), mass and colour, its stripes
painted by a texture, so the camera sees the stripes and the LiDAR hits the true surface.
The car's body is a box driven kinematically: each control step ``set_car_pose`` puts it at
the vehicle model's pose and velocity, and ``step_physics`` lets it push the cones it meets.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p

from fsai.cones import LARGE_CONE, SMALL_CONE, ConeShape
from fsai.frames import BodyOutline
from fsai.sim.sensor_config import ConeColour, WorldConfig
from fsai.track.layout import Track

CAR_COLLISION_GROUP = 2  # the car's body; every other body is in pybullet's default group, 1
RAYS_WITHOUT_CAR = 1  # a ray test's collision mask that meets every body but the car's


@dataclass(frozen=True)
class ConeMesh:
    """Triangles of a cone's visible surface in its base frame, with texture coordinates."""

    vertices: np.ndarray  # (V, 3) float64
    normals: np.ndarray  # (V, 3)
    uvs: np.ndarray  # (V, 2); v = height / cone height
    indices: np.ndarray  # (T * 3,) int


def car_centre_in_base(body: BodyOutline) -> tuple[float, float, float]:
    """The centre of the car's box in base_link (m)."""
    return ((body.front_m - body.rear_m) / 2.0, 0.0, (body.bottom_m + body.top_m) / 2.0)


def car_half_extents(body: BodyOutline) -> tuple[float, float, float]:
    """The half extents (m) of the car's box."""
    height = body.top_m - body.bottom_m
    return ((body.rear_m + body.front_m) / 2.0, body.half_width_m, height / 2.0)


def cone_body_vertices(shape: ConeShape, segments: int) -> np.ndarray:
    """Vertices (2 * segments, 3) of the truncated-cone body (its convex hull is the body)."""
    ang = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring = np.column_stack([np.cos(ang), np.sin(ang)])
    z0, z1 = shape.plate_thickness_m, shape.height_m
    bottom = np.column_stack([ring * shape.base_diameter_m / 2.0, np.full(segments, z0)])
    top = np.column_stack([ring * shape.top_diameter_m / 2.0, np.full(segments, z1)])
    return np.concatenate([bottom, top])


def cone_visual_mesh(shape: ConeShape, segments: int) -> ConeMesh:
    """The plate (a box) and the body (sides and top cap) as one textured triangle mesh."""
    verts: list[np.ndarray] = []
    norms: list[np.ndarray] = []
    uvs: list[np.ndarray] = []
    tris: list[np.ndarray] = []
    h = shape.height_m

    def add(v: np.ndarray, n: np.ndarray, t: np.ndarray) -> None:
        base = sum(len(x) for x in verts)
        verts.append(v)
        norms.append(n)
        uvs.append(np.column_stack([np.full(len(v), 0.5), v[:, 2] / h]))
        tris.append(t + base)

    # plate: six faces of the box, four vertices each
    w, t = shape.plate_width_m / 2.0, shape.plate_thickness_m
    quad = np.array([0, 1, 2, 0, 2, 3])
    for axis in range(3):
        for sign in (-1.0, 1.0):
            normal = np.zeros(3)
            normal[axis] = sign
            u_ax, v_ax = [a for a in range(3) if a != axis]
            corners = []
            for cu, cv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                c = np.zeros(3)
                c[axis] = sign
                c[u_ax], c[v_ax] = cu, cv
                corners.append(c)
            pts = np.array(corners) * (w, w, t / 2.0) + (0.0, 0.0, t / 2.0)
            order = (
                quad
                if np.dot(np.cross(pts[1] - pts[0], pts[2] - pts[0]), normal) > 0
                else quad[::-1]
            )
            add(pts, np.tile(normal, (4, 1)), order)
    # sides: smooth normals, a seam column duplicated
    ang = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    r0, r1 = shape.base_diameter_m / 2.0, shape.top_diameter_m / 2.0
    z0 = shape.plate_thickness_m
    slope = (r0 - r1) / (h - z0)
    side_v, side_n = [], []
    for a in ang:
        ca, sa = math.cos(a), math.sin(a)
        n = np.array([ca, sa, slope]) / math.sqrt(1.0 + slope * slope)
        side_v += [(r0 * ca, r0 * sa, z0), (r1 * ca, r1 * sa, h)]
        side_n += [n, n]
    side_t = []
    for k in range(segments):
        a, b, c, d = 2 * k, 2 * k + 1, 2 * k + 2, 2 * k + 3
        side_t += [a, c, b, b, c, d]
    add(np.array(side_v), np.array(side_n), np.array(side_t))
    # top cap: a fan around its centre
    cap_v = [(0.0, 0.0, h)] + [(r1 * math.cos(a), r1 * math.sin(a), h) for a in ang[:-1]]
    cap_t = []
    for k in range(segments):
        cap_t += [0, 1 + k, 1 + (k + 1) % segments]
    add(np.array(cap_v), np.tile((0.0, 0.0, 1.0), (segments + 1, 1)), np.array(cap_t))
    return ConeMesh(
        vertices=np.concatenate(verts),
        normals=np.concatenate(norms),
        uvs=np.concatenate(uvs),
        indices=np.concatenate(tris).astype(int),
    )


def stripe_texture(shape: ConeShape, colour: ConeColour, rows: int) -> np.ndarray:
    """A (rows, 2, 3) uint8 texture: row 0 is the cone's top, the last row its base."""
    heights = (rows - 1 - np.arange(rows) + 0.5) / rows * shape.height_m
    stripe = np.zeros(rows, dtype=bool)
    for lo, hi in shape.stripe_bands_m:
        stripe |= (heights >= lo) & (heights <= hi)
    body = np.array(colour.body_rgb)
    band = np.array(colour.stripe_rgb)
    rgb = np.where(stripe[:, None], band, body)
    return np.repeat(np.round(rgb * 255.0).astype(np.uint8)[:, None, :], 2, axis=1)


def write_tga(path: Path, rgb: np.ndarray) -> None:
    """Write an (H, W, 3) uint8 image as an uncompressed, top-left-origin TGA file."""
    h, w, _ = rgb.shape
    header = bytes([0, 0, 2, 0, 0, 0, 0, 0, 0, 0, 0, 0, w & 255, w >> 8, h & 255, h >> 8, 24, 0x20])
    path.write_bytes(header + np.ascontiguousarray(rgb[:, :, ::-1]).tobytes())


def write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Write a triangle mesh as a Wavefront OBJ file (faces are 0-based triples)."""
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def _hull_faces(n: int) -> np.ndarray:
    """Side and cap triangles over ``cone_body_vertices`` (bottom ring 0..n-1, top n..2n-1)."""
    faces = []
    for k in range(n):
        j = (k + 1) % n
        faces += [(k, j, n + k), (n + k, j, n + j)]
    for k in range(1, n - 1):
        faces += [(0, k + 1, k), (n, n + k, n + k + 1)]
    return np.array(faces)


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` about z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


class World:
    """A pybullet world built from a Track: ground, cones and the car's body.

    Parameters
    ----------
    track : the cone layout; cone ``k`` of ``track.cones`` is body ``cone_body_ids()[k]``.
    gui : open pybullet's GUI instead of the headless DIRECT mode.
    seed : reserved for randomised bodies; the world itself is deterministic.
    config : physics and body settings (the packaged defaults when None).
    """

    def __init__(
        self,
        track: Track,
        gui: bool = False,
        seed: int = 0,
        config: WorldConfig | None = None,
        body: BodyOutline | None = None,
    ) -> None:
        self.track = track
        self.config = config or WorldConfig()
        self.body = body or BodyOutline()
        self.seed = seed
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        if self.client < 0:
            raise RuntimeError("pybullet could not connect")
        self._tmp = tempfile.TemporaryDirectory(prefix="fsai_world_")
        cid = self.client
        cfg = self.config
        p.setGravity(0.0, 0.0, -cfg.gravity_mps2, physicsClientId=cid)
        p.setTimeStep(cfg.time_step_s, physicsClientId=cid)
        self.ground_id = self._make_ground()
        self._cone_ids = self._make_cones()
        self._cached_states: np.ndarray | None = None  # for cone_states_near
        self._physics_lag_s = 0.0  # simulated time not yet stepped by the physics
        self._cones_moving = np.zeros(len(self._cone_ids), dtype=bool)
        self.car_id = self._make_car()
        start = track.car_start
        self.set_car_pose(start.x, start.y, start.yaw)
        self._label_of_body = {self.ground_id: -1, self.car_id: -2}
        for k, body in enumerate(self._cone_ids):
            self._label_of_body[body] = k

    # ---------------------------------------------------------------------------------------
    # construction
    # ---------------------------------------------------------------------------------------

    def _make_ground(self) -> int:
        cid, cfg = self.client, self.config
        half = (cfg.ground_half_size_m, cfg.ground_half_size_m, 0.5)
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
        vis = p.createVisualShape(
            p.GEOM_BOX, halfExtents=half, rgbaColor=(*cfg.ground_rgb, 1.0), physicsClientId=cid
        )
        body = p.createMultiBody(0.0, col, vis, basePosition=(0.0, 0.0, -0.5), physicsClientId=cid)
        p.changeDynamics(body, -1, lateralFriction=cfg.ground_friction, physicsClientId=cid)
        return body

    def _cone_kind(self, shape: ConeShape, mass: float) -> tuple[int, int, float, float]:
        """Collision and visual shape ids, mass and centre-of-mass height of one cone size."""
        cid, cfg = self.client, self.config
        n = cfg.cone_mesh_segments
        size = "large" if shape.is_large else "small"
        obj = Path(self._tmp.name) / f"cone_{size}.obj"
        write_obj(obj, cone_body_vertices(shape, n), _hull_faces(n))
        w, t = shape.plate_width_m / 2.0, shape.plate_thickness_m / 2.0
        col = p.createCollisionShapeArray(
            [p.GEOM_BOX, p.GEOM_MESH],
            halfExtents=[[w, w, t], [0.0, 0.0, 0.0]],
            fileNames=["", str(obj)],
            collisionFramePositions=[[0.0, 0.0, t], [0.0, 0.0, 0.0]],
            physicsClientId=cid,
        )
        mesh = cone_visual_mesh(shape, n)
        vis = p.createVisualShape(
            p.GEOM_MESH,
            vertices=mesh.vertices.tolist(),
            indices=mesh.indices.tolist(),
            uvs=mesh.uvs.tolist(),
            normals=mesh.normals.tolist(),
            physicsClientId=cid,
        )
        if col < 0 or vis < 0:
            raise RuntimeError(f"pybullet could not build the {size} cone's shapes")
        return col, vis, mass, cfg.cone_com_height_fraction * shape.height_m

    def _texture(self, colour: str, shape: ConeShape) -> int:
        cfg = self.config
        spec = cfg.colours.get(colour, cfg.colours.get("unknown", ConeColour()))
        size = "large" if shape.is_large else "small"
        path = Path(self._tmp.name) / f"{colour}_{size}.tga"
        write_tga(path, stripe_texture(shape, spec, cfg.cone_texture_rows))
        tex = p.loadTexture(str(path), physicsClientId=self.client)
        if tex < 0:
            raise RuntimeError(f"pybullet could not load the texture {path}")
        return tex

    def _make_cones(self) -> list[int]:
        cid, cfg = self.client, self.config
        kinds = {
            False: self._cone_kind(SMALL_CONE, cfg.small_cone_mass_kg),
            True: self._cone_kind(LARGE_CONE, cfg.large_cone_mass_kg),
        }
        textures: dict[tuple[str, bool], int] = {}
        self._com_height = np.zeros(len(self.track.cones))
        ids = []
        for k, cone in enumerate(self.track.cones):
            col, vis, mass, com_z = kinds[cone.is_large]
            key = (cone.colour, cone.is_large)
            if key not in textures:
                textures[key] = self._texture(
                    cone.colour, LARGE_CONE if cone.is_large else SMALL_CONE
                )
            body = p.createMultiBody(
                mass,
                col,
                vis,
                basePosition=(cone.x, cone.y, 0.0),
                baseInertialFramePosition=(0.0, 0.0, com_z),
                physicsClientId=cid,
            )
            p.changeVisualShape(
                body, -1, textureUniqueId=textures[key], rgbaColor=(1, 1, 1, 1), physicsClientId=cid
            )
            p.changeDynamics(
                body,
                -1,
                lateralFriction=cfg.cone_lateral_friction,
                rollingFriction=cfg.cone_rolling_friction,
                restitution=cfg.cone_restitution,
                # a cone at rest sleeps: Bullet skips it until the car (or a cone) wakes it
                activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING | p.ACTIVATION_STATE_SLEEP,
                physicsClientId=cid,
            )
            self._com_height[k] = com_z
            ids.append(body)
        return ids

    def _make_car(self) -> int:
        cid, car = self.client, self.config.car
        half = car_half_extents(self.body)
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
        if car.visible:
            vis = p.createVisualShape(
                p.GEOM_BOX, halfExtents=half, rgbaColor=(*car.rgb, 1.0), physicsClientId=cid
            )
        else:  # pybullet draws the collision shape of a body without a visual: a 1 mm dot
            vis = p.createVisualShape(p.GEOM_SPHERE, radius=0.001, physicsClientId=cid)
        body = p.createMultiBody(car.mass_kg, col, vis, physicsClientId=cid)
        # no damping, no ground contact: between control steps it coasts at the set velocity
        p.changeDynamics(body, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        p.setCollisionFilterPair(body, self.ground_id, -1, -1, 0, physicsClientId=cid)
        # its own collision group (colliding with every body as before), for ray tests that
        # pass it over (RAYS_WITHOUT_CAR)
        p.setCollisionFilterGroupMask(body, -1, CAR_COLLISION_GROUP, -1, physicsClientId=cid)
        return body

    # ---------------------------------------------------------------------------------------
    # driving and stepping
    # ---------------------------------------------------------------------------------------

    def set_car_pose(
        self,
        x: float,
        y: float,
        yaw: float,
        vx: float = 0.0,
        vy: float = 0.0,
        yaw_rate: float = 0.0,
    ) -> None:
        """Put base_link at (x, y, yaw) in the track frame, moving at (vx, vy) in base_link
        (m/s) and turning at ``yaw_rate`` (rad/s); the body box follows."""
        cx, cy, cz = car_centre_in_base(self.body)
        c, s = math.cos(yaw), math.sin(yaw)
        pos = (x + c * cx - s * cy, y + s * cx + c * cy, cz)
        p.resetBasePositionAndOrientation(
            self.car_id, pos, yaw_quaternion(yaw), physicsClientId=self.client
        )
        # velocity of the box's centre: base velocity plus yaw_rate x (centre - base)
        vwx, vwy = c * vx - s * vy, s * vx + c * vy
        rx, ry = pos[0] - x, pos[1] - y
        lin = (vwx - yaw_rate * ry, vwy + yaw_rate * rx, 0.0)
        p.resetBaseVelocity(self.car_id, lin, (0.0, 0.0, yaw_rate), physicsClientId=self.client)

    def step_physics(self, dt: float) -> None:
        """Advance the physics by ``dt`` seconds in fixed steps of ``config.time_step_s``."""
        cfg, cid = self.config, self.client
        # Whole physics steps only; the remainder carries over so that physics time keeps up.
        self._physics_lag_s += dt
        n = int(self._physics_lag_s / cfg.time_step_s + 1e-9)
        self._physics_lag_s -= n * cfg.time_step_s
        lift = (0.0, 0.0, cfg.car.mass_kg * cfg.gravity_mps2)
        for _ in range(n):
            # the kinematic car does not fall: gravity cancelled at its centre of mass
            pos, _ = p.getBasePositionAndOrientation(self.car_id, physicsClientId=cid)
            p.applyExternalForce(self.car_id, -1, lift, pos, p.WORLD_FRAME, physicsClientId=cid)
            p.stepSimulation(physicsClientId=cid)

    # ---------------------------------------------------------------------------------------
    # queries
    # ---------------------------------------------------------------------------------------

    def cone_body_ids(self) -> list[int]:
        """pybullet body ids of the cones, in ``track.cones`` order."""
        return list(self._cone_ids)

    def label_of_body(self, body_id: int) -> int:
        """Ground-truth label of a body: cone index k, -1 ground, -2 car, -4 anything else."""
        return self._label_of_body.get(body_id, -4)

    def label_lookup(self) -> np.ndarray:
        """An int32 array mapping body id + 1 to its label (index 0 is "no body": -3)."""
        n = p.getNumBodies(physicsClientId=self.client)
        lut = np.full(n + 1, -4, dtype=np.int32)
        lut[0] = -3
        for body, label in self._label_of_body.items():
            lut[body + 1] = label
        return lut

    def cone_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Base-frame origins (N, 3) and rotation matrices (N, 3, 3) of the cones."""
        cid = self.client
        n = len(self._cone_ids)
        origins = np.zeros((n, 3))
        rots = np.zeros((n, 3, 3))
        for k, body in enumerate(self._cone_ids):
            pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=cid)
            rot = np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)
            rots[k] = rot
            # pybullet reports the centre of mass; the base frame is com_height below it
            origins[k] = np.asarray(pos) - rot[:, 2] * self._com_height[k]
        return origins, rots

    def cone_states(self) -> np.ndarray:
        """(N, 4): base centre x, y, z (m) and tilt from vertical (rad), in track.cones order."""
        origins, rots = self.cone_poses()
        tilt = np.arccos(np.clip(rots[:, 2, 2], -1.0, 1.0))
        return np.column_stack([origins, tilt])

    def cone_states_near(self, xy: tuple[float, float], radius_m: float) -> np.ndarray:
        """The same as cone_states(), querying pybullet only for the cones that can have moved.

        A cone can move only when something touches it: the car (cones within `radius_m` of
        `xy`), or a cone that is itself moving (cones within 1 m of one that moved since the
        last call). The others keep their last state. Exact as long as `radius_m` covers the
        car's reach between two calls.
        """
        if self._cached_states is None:
            self._cached_states = self.cone_states()
            return self._cached_states.copy()
        states = self._cached_states
        near = np.hypot(states[:, 0] - xy[0], states[:, 1] - xy[1]) <= radius_m
        for k in np.flatnonzero(self._cones_moving):
            near |= np.hypot(states[:, 0] - states[k, 0], states[:, 1] - states[k, 1]) <= 1.0
        cid = self.client
        moving = np.zeros(len(states), dtype=bool)
        for k in np.flatnonzero(near):
            pos, quat = p.getBasePositionAndOrientation(self._cone_ids[k], physicsClientId=cid)
            rot = np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)
            origin = np.asarray(pos) - rot[:, 2] * self._com_height[k]
            new = np.array([*origin, math.acos(min(1.0, max(-1.0, rot[2, 2])))])
            moving[k] = np.max(np.abs(new - states[k])) > 1e-4
            states[k] = new
        self._cones_moving = moving
        return states.copy()

    def cone_base_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """pybullet's poses of the cones as it reports them: positions (N, 3) of the centres
        of mass and quaternions (N, 4; x, y, z, w), in track.cones order.

        ``set_cone_base_poses`` on another World of the same Track puts its cones exactly here
        (used to mirror the cones into a second renderer).
        """
        cid = self.client
        n = len(self._cone_ids)
        positions = np.zeros((n, 3))
        quaternions = np.zeros((n, 4))
        for k, body in enumerate(self._cone_ids):
            pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=cid)
            positions[k] = pos
            quaternions[k] = quat
        return positions, quaternions

    def set_cone_base_poses(
        self, indices: np.ndarray, positions: np.ndarray, quaternions: np.ndarray
    ) -> None:
        """Put cones ``indices`` at poses of ``cone_base_poses`` (rows matching ``indices``)."""
        cid = self.client
        for k, pos, quat in zip(np.asarray(indices, int), positions, quaternions, strict=True):
            p.resetBasePositionAndOrientation(
                self._cone_ids[k], pos.tolist(), quat.tolist(), physicsClientId=cid
            )
        if len(indices):
            self._cached_states = None  # cone_states_near: query every cone again

    def car_box(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The car body's centre (3,), rotation (3, 3) and half extents (3,), from pybullet."""
        pos, quat = p.getBasePositionAndOrientation(self.car_id, physicsClientId=self.client)
        rot = np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)
        return np.asarray(pos), rot, np.asarray(car_half_extents(self.body))

    def close(self) -> None:
        """Disconnect from pybullet and remove the temporary meshes and textures."""
        if self.client >= 0:
            p.disconnect(physicsClientId=self.client)
            self.client = -1
        self._tmp.cleanup()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
