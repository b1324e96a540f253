"""Parametric recipes of the seven categories (bottle, bowl, cup, plate, mug, sugarbowl, teapot).

This room only draws parameters from a ``numpy.random.Generator`` and adds parts
to a :class:`Parts` collector; it never touches pybullet or the file system.
All lengths are metres in the object frame: axis of revolution z, base on z = 0.
Wall profiles are B-spline control polygons of (r, z, thickness) along the wall's
centreline, starting on the axis (the floor) and ending at the rim.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import trimesh

from grasp_env.objects import geometry as geo

COLLISION_MARGIN: float = 0.001
VISUAL_TOL = 0.5e-3  # profile simplification of the visual mesh, metres
N_THETA = 44  # angular segments of the visual mesh


@dataclass
class Parts:
    """Collects the visual meshes and convex cells of one object's parts.

    Attributes:
        collision_tol: profile tolerance of the collision cells, metres.
        sagitta: angular chord sagitta of the collision cells, metres.
    """

    collision_tol: float = 0.8e-3
    sagitta: float = 1.0e-3
    meshes: list[trimesh.Trimesh] = field(default_factory=list)
    cells: list[np.ndarray] = field(default_factory=list)

    def wall(self, ctrl: list[tuple[float, float, float]]) -> np.ndarray:
        """Add a wall of revolution; returns its dense (N, 3) centreline (r, z, t)."""
        line = geo.bspline(np.array(ctrl), n=160)
        line[0, 0] = 0.0
        self.meshes.append(geo.wall_mesh(line, VISUAL_TOL, N_THETA))
        m = COLLISION_MARGIN
        self.cells += geo.wall_cells(line, m, self.collision_tol, self.sagitta)
        return line

    def solid(
        self, ctrl: list[tuple[float, float]], smooth: bool = True, n_theta: int = N_THETA
    ) -> np.ndarray:
        """Add a solid of revolution from its side control polygon (z increasing).

        With ``smooth`` the side is the B-spline of ``ctrl``, else the polyline itself.
        """
        side = geo.bspline(np.array(ctrl), n=120) if smooth else np.array(ctrl, float)
        self.meshes.append(geo.solid_mesh(side, VISUAL_TOL, n_theta))
        m = COLLISION_MARGIN
        self.cells += geo.solid_cells(side, m, self.collision_tol, self.sagitta)
        return side

    def tube(self, line: np.ndarray, radii: np.ndarray, angle: float = 0.0) -> None:
        """Add a tube (handle, spout) built in the x-z plane, rotated by ``angle`` about z."""
        mesh = geo.tube_mesh(line, radii)
        mesh.vertices = geo.rotate_z(mesh.vertices, angle)
        self.meshes.append(mesh)
        cells = geo.tube_cells(line, radii, COLLISION_MARGIN, self.collision_tol * 0.6)
        self.cells += [geo.rotate_z(c, angle) for c in cells]


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def wall_point(line: np.ndarray, z: float) -> tuple[np.ndarray, np.ndarray]:
    """Centreline point and outward normal of a wall at height ``z`` on its rising side.

    Args:
        line: (N, 3) dense centreline (r, z, t), metres.
        z: height, metres.

    Returns:
        point (3,) and unit normal (3,) in the x-z plane (azimuth 0).
    """
    normals = geo.curve_normals(line[:, :2])
    for i in range(len(line) - 1):
        z0, z1 = line[i, 1], line[i + 1, 1]
        if z0 <= z < z1:
            w = (z - z0) / (z1 - z0)
            r = (1 - w) * line[i, 0] + w * line[i + 1, 0]
            n = (1 - w) * normals[i] + w * normals[i + 1]
            n /= np.linalg.norm(n)
            return np.array([r, 0.0, z]), np.array([n[0], 0.0, n[1]])
    raise ValueError(f"height {z:.4f} m is not on the wall")


def flat_radius(line: np.ndarray) -> float:
    """Largest radius up to which the wall's underside stays flat (foot rings fit there)."""
    outer, _ = geo.wall_offsets(line)
    z0 = outer[0, 1]
    lifted = np.nonzero(outer[:, 1] > z0 + 0.2e-3)[0]
    return float(outer[lifted[0] - 1, 0]) if len(lifted) else float(outer[-1, 0])


def foot(parts: Parts, line: np.ndarray, r_out: float, height: float, ring: float) -> float:
    """Add a foot (solid disk or ring) below a floor; it is the object's single table contact.

    The collision model is one 360-degree cell over the foot's outer outline, so
    it also fills the recess under a foot ring (invisible from above).

    Args:
        parts: collector.
        line: the vessel wall's centreline (its floor starts at height ``height``).
        r_out: wanted outer radius, metres (clipped to the flat part of the floor).
        height: foot height, metres.
        ring: ring width, metres (0 for a solid disk).

    Returns:
        The outer radius actually used, metres.
    """
    r_out = min(r_out, flat_radius(line) - 1.5e-3)
    top = height + 1.0e-3  # overlap the floor so the union fuses
    chamfer = min(1.5e-3, 0.4 * height)
    r_in = 0.0 if ring <= 0 else max(r_out - ring, 0.0)
    poly = [(r_in, 0.0), (r_out - chamfer, 0.0), (r_out, chamfer), (r_out, top), (r_in, top)]
    if r_in == 0.0:
        poly = [(0.0, 0.0), *poly[1:4], (0.0, top)]
    parts.meshes.append(geo.revolve(np.array(poly), N_THETA))
    side = np.array([(r_out - chamfer, 0.0), (r_out, chamfer), (r_out, height)])
    pts = geo.solid_cells(side, COLLISION_MARGIN, parts.collision_tol, parts.sagitta)
    parts.cells.append(np.vstack(pts))
    return r_out


def loop_handle(
    line: np.ndarray, z_top: float, z_bot: float, reach: float, squareness: float
) -> np.ndarray:
    """Centreline of a loop handle from the wall at ``z_top`` out and back to ``z_bot``.

    Args:
        line: wall centreline (N, 3).
        z_top: upper attachment height, metres.
        z_bot: lower attachment height, metres.
        reach: how far the control polygon goes out from the wall, metres.
        squareness: 0 (round C) .. 1 (squared D shape).

    Returns:
        (24, 3) centreline in the x-z plane, starting and ending buried in the wall.
    """
    p0, n0 = wall_point(line, z_top)
    p1, n1 = wall_point(line, z_bot)
    up = np.array([0.0, 0.0, 1.0])
    span = z_top - z_bot
    c0 = p0 + n0 * reach * (0.6 + 0.6 * squareness) + up * 0.25 * span * squareness
    c1 = p1 + n1 * reach * (0.6 + 0.6 * squareness) - up * 0.15 * span * squareness
    mid = np.array([max(p0[0], p1[0]) + reach * 1.3, 0.0, 0.5 * (p0[2] + p1[2])])
    return geo.bezier(np.array([p0, c0, mid, c1, p1]), 24)


def _ctrl_side(rb: float, rt: float, z0: float, z1: float, bulge: float, t: float) -> list:
    """Side control points from (rb, z0) to (rt, z1) with a bulge, thickness t."""
    out = []
    for s in (0.2, 0.45, 0.7, 0.9):
        out.append((rb + (rt - rb) * s + bulge * np.sin(np.pi * s), z0 + (z1 - z0) * s, t))
    return out


def mug(rng: np.random.Generator, parts: Parts) -> dict:
    """Mug: 8-11 cm tall, straight/barrel/flared/tapered body, one loop handle."""
    p = {
        "style": str(rng.choice(["straight", "barrel", "flared", "tapered"])),
        "height": _u(rng, 0.082, 0.108),
        "radius": _u(rng, 0.036, 0.044),
        "wall": _u(rng, 0.0035, 0.0055),
        "floor": _u(rng, 0.005, 0.008),
        "foot_h": _u(rng, 0.002, 0.004),
        "handle_reach": _u(rng, 0.022, 0.034),
        "handle_a": _u(rng, 0.004, 0.0055),
        "handle_b": _u(rng, 0.005, 0.0075),
        "handle_square": _u(rng, 0.0, 1.0),
        "handle_top": _u(rng, 0.72, 0.85),
        "handle_bot": _u(rng, 0.18, 0.32),
    }
    big, t = p["radius"] - p["wall"] / 2, p["wall"]
    rb, rt, bulge = {
        "straight": (big, big, 0.0),
        "barrel": (big * 0.9, big * 0.92, big * 0.12),
        "flared": (big * 0.82, big, -big * 0.03),
        "tapered": (big, big * 0.8, 0.0),
    }[p["style"]]
    zf = p["foot_h"] + p["floor"] / 2
    top = p["height"]
    ctrl = [(0, zf, p["floor"]), (rb * 0.4, zf, p["floor"]), (rb * 0.75, zf, t), (rb, zf, t)]
    ctrl += _ctrl_side(rb, rt, zf, top, bulge, t) + [(rt, top, t + 0.8e-3)]
    line = parts.wall(ctrl)
    foot(parts, line, rb - 0.004, p["foot_h"], 0.0)
    h0, h1 = zf + (top - zf) * p["handle_top"], zf + (top - zf) * p["handle_bot"]
    hl = loop_handle(line, h0, h1, p["handle_reach"], p["handle_square"])
    radii = np.tile([p["handle_a"], p["handle_b"]], (len(hl), 1))
    parts.tube(hl, radii)
    return p


def cup(rng: np.random.Generator, parts: Parts) -> dict:
    """Cup without handle (tumbler / paper cup / beaker), 7-12 cm tall, tapered."""
    p = {
        "style": str(rng.choice(["paper", "tumbler", "beaker"])),
        "height": _u(rng, 0.072, 0.118),
        "radius": _u(rng, 0.032, 0.045),
        "taper": _u(rng, 0.65, 0.85),
        "wall": _u(rng, 0.0032, 0.0045),
        "bulge": _u(rng, -0.002, 0.003),
        "lip": _u(rng, 0.0005, 0.002),
    }
    if p["style"] == "beaker":
        p["taper"] = _u(rng, 0.86, 0.97)
    thick_floor = p["style"] == "tumbler"
    p["floor"] = _u(rng, 0.008, 0.014) if thick_floor else _u(rng, 0.004, 0.006)
    p["foot_h"] = _u(rng, 0.004, 0.008) if p["style"] == "paper" else _u(rng, 0.0015, 0.003)
    t = p["wall"]
    rt = p["radius"] - t / 2
    rb = rt * p["taper"]
    zf = p["foot_h"] + p["floor"] / 2
    top = p["height"]
    ctrl = [(0, zf, p["floor"]), (rb * 0.4, zf, p["floor"]), (rb * 0.8, zf, t), (rb, zf, t)]
    ctrl += _ctrl_side(rb, rt, zf, top, p["bulge"], t)
    ctrl.append((rt + (rt - rb) * 0.05, top, t + p["lip"]))
    line = parts.wall(ctrl)
    ring = 0.003 if p["style"] == "paper" else 0.0
    foot(parts, line, rb + 0.001, p["foot_h"], ring)
    return p


def bowl(rng: np.random.Generator, parts: Parts) -> dict:
    """Bowl: 11-20 cm across, 5-9 cm high, round/conical/deep profile, foot ring."""
    p = {
        "style": str(rng.choice(["round", "conical", "deep"])),
        "diameter": _u(rng, 0.115, 0.195),
        "wall": _u(rng, 0.0035, 0.0055),
        "foot_h": _u(rng, 0.004, 0.008),
        "foot_frac": _u(rng, 0.32, 0.45),
        "rim_angle_deg": _u(rng, 5.0, 35.0),
        "lip": _u(rng, 0.0, 0.0015),
    }
    p["height"] = _u(rng, 0.055, 0.088) if p["style"] == "deep" else _u(rng, 0.05, 0.075)
    t = p["wall"]
    big = p["diameter"] / 2 - t / 2
    rf = big * (p["foot_frac"] + 0.08)
    zf = p["foot_h"] + t / 2
    top = p["height"]
    a = np.radians(p["rim_angle_deg"])
    belly = {"round": 0.75, "conical": 0.35, "deep": 0.9}[p["style"]]
    lift = {"round": 0.3, "conical": 0.35, "deep": 0.45}[p["style"]]
    ctrl = [(0, zf, t), (rf * 0.5, zf, t), (rf, zf, t)]
    ctrl.append((rf + (big - rf) * belly, zf, t))
    ctrl.append((big - (top - zf) * lift * np.tan(a) * 1.2, top - (top - zf) * lift, t))
    ctrl.append((big, top, t + p["lip"]))
    line = parts.wall(ctrl)
    foot(parts, line, big * p["foot_frac"], p["foot_h"], _u(rng, 0.004, 0.007))
    return p


def plate(rng: np.random.Generator, parts: Parts) -> dict:
    """Plate: 15-27 cm across, 1.5-3 cm high, flat well, a shallow marly, an upturned lip.

    The outer lip rises steeply (62-80 degrees) for at least 7 mm, like a rimmed dinner or
    pasta plate: that is what a parallel jaw can pinch from above (one finger outside the
    plate, one over the well). A flat, gently sloping rim cannot be grasped by a rigid
    two-finger gripper without sliding the plate to the table's edge.
    """
    p = {
        "style": str(rng.choice(["dinner", "soup", "coupe"])),
        "diameter": _u(rng, 0.155, 0.265),
        "wall": _u(rng, 0.004, 0.0055),
        "foot_h": _u(rng, 0.003, 0.005),
        "foot_frac": _u(rng, 0.35, 0.5),
        "well_frac": _u(rng, 0.55, 0.7),
        "rim_angle_deg": _u(rng, 8.0, 22.0),
        "lip_angle_deg": _u(rng, 62.0, 80.0),
    }
    p["height"] = _u(rng, 0.024, 0.030) if p["style"] == "soup" else _u(rng, 0.019, 0.025)
    t = p["wall"]
    big = p["diameter"] / 2 - t / 2
    rw = big * p["well_frac"]
    zf = p["foot_h"] + t / 2
    top = p["height"] - t / 2
    lip_h = max(0.008, 0.65 * (top - zf))
    lip_w = lip_h / np.tan(np.radians(p["lip_angle_deg"]))
    z_lip = top - lip_h  # where the lip starts, at the outer edge of the marly
    r_lip = big - lip_w
    ctrl = [(0, zf, t), (rw * 0.5, zf, t), (rw * 0.8, zf, t), (rw, zf, t)]
    if p["style"] == "coupe":  # one smooth curve from the well up into the lip
        ctrl.append((rw + (r_lip - rw) * 0.7, zf + (z_lip - zf) * 0.3, t))
    else:  # a straight marly at the rim angle
        marly = min(np.tan(np.radians(p["rim_angle_deg"])) * (r_lip - rw), z_lip - zf)
        ctrl.append((rw + (r_lip - rw) * 0.15, zf + 0.2 * (z_lip - zf), t))
        ctrl.append((r_lip - 0.004, zf + marly * 0.9, t))
    ctrl += [(r_lip, z_lip, t), (big - 0.3 * lip_w, top - 0.3 * lip_h, t), (big, top, t)]
    line = parts.wall(ctrl)
    foot(parts, line, big * p["foot_frac"], p["foot_h"], _u(rng, 0.004, 0.007))
    return p


def _belly_pot(rng: np.random.Generator, parts: Parts, p: dict) -> np.ndarray:
    """Round pot body with a collar, a lid and a knob (sugarbowl, teapot)."""
    t = p["wall"]
    big = p["diameter"] / 2 - t / 2
    ro = big * p["opening_frac"]
    rf = big * p["floor_frac"]
    zf = p["foot_h"] + t / 2
    top = p["body_height"]
    zb = zf + (top - zf) * p["belly_frac"]
    collar = p["collar"]
    zs = top - collar - 0.12 * (top - zf)
    ctrl = [(0, zf, t), (rf * 0.5, zf, t), (rf, zf, t), (big, zf + 0.12 * (top - zf), t)]
    ctrl += [(big * 1.04, zb, t), (big, zb + 0.35 * (zs - zb), t)]
    ctrl += [(ro + (big - ro) * 0.45, zs, t), (ro, top - collar, t)]
    ctrl += [(ro, top - collar / 2, t), (ro, top, t)]
    line = parts.wall(ctrl)
    foot(parts, line, rf * p["foot_frac"], p["foot_h"], p["foot_ring"])
    tl = p["lid_wall"]
    zl = top + p["lid_height"]
    rk = p["knob_neck"] + 0.002
    flange = top + tl / 2 - 0.0008
    edge = ro + t / 2 + 0.0015
    parts.wall(
        [
            (0, zl, tl),
            (rk * 0.6, zl, tl),
            (rk * 1.4, zl, tl),
            (ro * 0.75, zl - 0.5 * (zl - flange), tl),
            (ro - 0.004, flange, tl),
            (ro, flange, tl),
            (edge, flange, tl),
        ]
    )
    zk, hk, rn, rball = zl + tl / 2 - 0.0015, p["knob_height"], p["knob_neck"], p["knob_radius"]
    parts.solid(
        [
            (rn * 1.3, zk),
            (rn, zk + 0.15 * hk),
            (rn, zk + 0.3 * hk),
            (rball, zk + 0.55 * hk),
            (rball * 0.9, zk + 0.85 * hk),
            (rball * p["knob_flat"], zk + hk),
        ],
        n_theta=32,
    )
    return line


def _pot_params(rng: np.random.Generator, diameter: tuple, height: tuple) -> dict:
    return {
        "diameter": _u(rng, *diameter),
        "body_height": _u(rng, *height),
        "wall": _u(rng, 0.0032, 0.0042),
        "opening_frac": _u(rng, 0.55, 0.72),
        "floor_frac": _u(rng, 0.55, 0.7),
        "belly_frac": _u(rng, 0.35, 0.55),
        "foot_h": _u(rng, 0.003, 0.006),
        "foot_frac": _u(rng, 0.75, 0.95),
        "foot_ring": float(rng.choice([0.0, 0.005])),
        "lid_wall": _u(rng, 0.003, 0.004),
        "lid_height": _u(rng, 0.006, 0.016),
        "knob_neck": _u(rng, 0.004, 0.006),
        "knob_radius": _u(rng, 0.007, 0.012),
        "knob_height": _u(rng, 0.012, 0.022),
        "knob_flat": _u(rng, 0.2, 0.7),
        "collar": _u(rng, 0.008, 0.014),
    }


def sugarbowl(rng: np.random.Generator, parts: Parts) -> dict:
    """Sugar bowl: round body 9-12 cm across, lid with knob, two small side handles."""
    p = _pot_params(rng, (0.09, 0.118), (0.06, 0.085))
    p.update(
        handle_reach=_u(rng, 0.01, 0.018),
        handle_a=_u(rng, 0.0035, 0.0045),
        handle_b=_u(rng, 0.004, 0.006),
        handle_square=_u(rng, 0.0, 1.0),
        handle_top=_u(rng, 0.68, 0.8),
        handle_span=_u(rng, 0.2, 0.32),
    )
    line = _belly_pot(rng, parts, p)
    zf, top = line[0, 1], p["body_height"]
    h0 = zf + (top - zf) * p["handle_top"]
    h1 = h0 - (top - zf) * p["handle_span"]
    hl = loop_handle(line, h0, h1, p["handle_reach"], p["handle_square"])
    radii = np.tile([p["handle_a"], p["handle_b"]], (len(hl), 1))
    parts.tube(hl, radii, 0.0)
    parts.tube(hl, radii, np.pi)
    return p


def teapot(rng: np.random.Generator, parts: Parts) -> dict:
    """Teapot: round body 12-18 cm across, lid with knob, a spout and a handle."""
    p = _pot_params(rng, (0.122, 0.175), (0.085, 0.12))
    p["opening_frac"] = _u(rng, 0.42, 0.58)
    p.update(
        handle_reach=_u(rng, 0.03, 0.045),
        handle_a=_u(rng, 0.005, 0.0065),
        handle_b=_u(rng, 0.006, 0.0085),
        handle_square=_u(rng, 0.0, 1.0),
        spout_z=_u(rng, 0.22, 0.38),
        spout_len=_u(rng, 0.05, 0.075),
        spout_angle_deg=_u(rng, 35.0, 60.0),
        spout_curve=_u(rng, 0.0, 1.0),
        spout_base=_u(rng, 0.009, 0.012),
        spout_tip=_u(rng, 0.0045, 0.006),
    )
    line = _belly_pot(rng, parts, p)
    zf, top = line[0, 1], p["body_height"]
    hl = loop_handle(
        line, zf + (top - zf) * 0.82, zf + (top - zf) * 0.3, p["handle_reach"], p["handle_square"]
    )
    parts.tube(hl, np.tile([p["handle_a"], p["handle_b"]], (len(hl), 1)), np.pi)
    base, n = wall_point(line, zf + (top - zf) * p["spout_z"])
    a = np.radians(p["spout_angle_deg"])
    tip_dir = np.array([np.cos(a), 0.0, np.sin(a)])
    tip = np.array([line[:, 0].max() + p["spout_len"] * 0.7, 0.0, top + 0.005])
    c0 = base + n * 0.02 * (0.5 + p["spout_curve"])
    c1 = tip - tip_dir * 0.03 * (0.5 + p["spout_curve"])
    sl = geo.bezier(np.array([base, c0, c1, tip]), 24)
    w = np.linspace(0.0, 1.0, len(sl))[:, None] ** 0.7
    r = (1 - w) * p["spout_base"] + w * p["spout_tip"]
    parts.tube(sl, np.hstack([r, r]))
    return p


def bottle(rng: np.random.Generator, parts: Parts) -> dict:
    """Bottle: solid, capped, 15-30 cm tall, 5-9 cm diameter, shoulder and neck."""
    p = {
        "style": str(rng.choice(["round", "conical", "waisted", "tall"])),
        "height": _u(rng, 0.16, 0.29),
        "diameter": _u(rng, 0.052, 0.088),
        "shoulder_frac": _u(rng, 0.55, 0.72),
        "neck_radius": _u(rng, 0.011, 0.016),
        "neck_len": _u(rng, 0.02, 0.05),
        "cap_h": _u(rng, 0.015, 0.025),
        "cap_extra": _u(rng, 0.0015, 0.003),
        "mass": _u(rng, 0.25, 0.65),
    }
    big, rn = p["diameter"] / 2, p["neck_radius"]
    h_body = p["height"] - p["cap_h"] * 0.6
    zs = p["height"] * p["shoulder_frac"]
    zn = h_body - p["neck_len"]
    waist = -0.08 * big if p["style"] == "waisted" else 0.0
    sh = {"round": 0.95, "conical": 0.55, "waisted": 0.9, "tall": 0.7}[p["style"]]
    ctrl = [
        (big - 0.003, 0.0),
        (big, 0.004),
        (big, zs * 0.3),
        (big + waist, zs * 0.55),
        (big, zs * 0.8),
        (big, zs),
        (rn + (big - rn) * sh, zs + (zn - zs) * 0.5),
        (rn, zn - 0.002),
        (rn, zn + 0.3 * (h_body - zn)),
        (rn, h_body),
    ]
    parts.solid(ctrl)
    rc, zc = rn + p["cap_extra"], p["height"]
    parts.solid([(rc, zc - p["cap_h"]), (rc, zc - 0.0015), (rc - 0.0015, zc)], smooth=False)
    return p


RECIPES: dict[str, Callable[[np.random.Generator, Parts], dict]] = {
    "bottle": bottle,
    "bowl": bowl,
    "cup": cup,
    "plate": plate,
    "mug": mug,
    "sugarbowl": sugarbowl,
    "teapot": teapot,
}
