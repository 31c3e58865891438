"""Physics checks of a robot description, and the RK4 stability check of a model.

Pinocchio's URDF parser accepts descriptions no robot can have, some silently: a negative
mass, an inertia that violates the triangle inequality, and a mass of ``nan`` or ``abc``
(urdfdom prints an error on stderr and Pinocchio builds the link with zero mass). A
controller built on such a model computes garbage (a singular M_q gives non-finite
torques). :func:`check_urdf_physics` rejects them with a :class:`ModelError` naming the
file, the link or joint and the problem:

- every ``<inertial>``: mass and the six inertia entries are numbers, finite; mass >= 0;
  the inertia matrix about the COM is positive semi-definite and its principal moments
  satisfy the triangle inequality ``I_a + I_b >= I_c`` (a rigid body's do);
- every moving joint: it moves some mass (the links it carries, through fixed joints and
  further joints, weigh > 0) and its limits are ordered (lower <= upper, effort and
  velocity >= 0);
- the joint-space inertia ``M_q`` (CRBA with the armature) at the neutral configuration is
  positive definite (smallest eigenvalue > 1e-12 times the largest).

:meth:`RobotModel.from_urdf` runs these checks. Of the 68 URDFs that example-robot-data
6.x ships and Pinocchio builds, 50 pass (Panda, UR3/5/10, Kinova, xArm7, Z1, Talos,
Solo, ...); 18 fail, mostly on the triangle inequality (Allegro, PR2, Romeo, ANYmal's
base). To use such a file knowingly, build the ``pin.Model`` yourself and pass it to
``RobotModel(model, ee_frame)``, which does not run them.

:func:`check_rk4_stability` checks that the reference model integrated by RK4 at the
control period does not blow up, :func:`check_velocity_loop` that the sampled endpoint
velocity feedback is not too fast for the period (both run by the controller), and
:func:`check_contact_stability` that the model damps a stiff contact enough (run by the
safety guard). The stability map in ``sim/studies/stability.py`` and ``docs/safety.md`` shows
where each matters.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from .deformation import DeformationModel
from .exceptions import ModelError, ParameterError

INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
MOVING_JOINTS = ("revolute", "continuous", "prismatic", "planar", "floating")
#: Relative tolerance of the inertia checks (URDF values are often printed with 4-6 digits).
INERTIA_RTOL = 1e-6
#: Moments below this are zero (kg m^2): round-off in files (1e-22, 1e-35) is not an error.
INERTIA_ATOL = 1e-12


def _number(source: str, where: str, what: str, text: str | None) -> float:
    if text is None:
        raise ModelError(source, f"{where}: {what} is missing")
    try:
        x = float(text)
    except ValueError:
        raise ModelError(source, f"{where}: {what} {text!r} is not a number") from None
    if not np.isfinite(x):
        raise ModelError(source, f"{where}: {what} {text!r} is not finite")
    return x


def check_inertial(source: str, link: str, inertial: ET.Element) -> float:
    """Check one ``<inertial>`` element; return its mass, kg."""
    where = f"link {link!r}"
    mass_el = inertial.find("mass")
    mass = _number(source, where, "mass", None if mass_el is None else mass_el.get("value"))
    if mass < 0.0:
        raise ModelError(source, f"{where}: mass {mass} kg is negative")
    inertia_el = inertial.find("inertia")
    if inertia_el is None:
        return mass
    v = {k: _number(source, where, f"inertia {k}", inertia_el.get(k)) for k in INERTIA_KEYS}
    matrix = np.array(
        [
            [v["ixx"], v["ixy"], v["ixz"]],
            [v["ixy"], v["iyy"], v["iyz"]],
            [v["ixz"], v["iyz"], v["izz"]],
        ]
    )
    moments = np.linalg.eigvalsh(matrix)
    tol = INERTIA_RTOL * float(np.abs(moments).max()) + INERTIA_ATOL
    if moments[0] < -tol:
        raise ModelError(
            source,
            f"{where}: inertia is not positive semi-definite (principal moments "
            f"{moments.tolist()} kg m^2)",
        )
    a, b, c = moments
    if a + b < c - tol:
        raise ModelError(
            source,
            f"{where}: inertia violates the triangle inequality (principal moments "
            f"{moments.tolist()} kg m^2: {a:.6g} + {b:.6g} < {c:.6g})",
        )
    if mass == 0.0 and moments[-1] > tol:
        raise ModelError(source, f"{where}: zero mass with a non-zero inertia")
    return mass


def check_urdf_physics(xml_text: str, model: pin.Model, source: str = "urdf") -> None:
    """Reject a URDF whose links or joints are not physical (see the module docstring).

    Args:
        xml_text: The URDF text (already known to be well-formed XML).
        model: The Pinocchio model built from it (with its armature set).
        source: File name (or ``"<urdf string>"``) for the error messages.

    Raises:
        ModelError: naming ``source``, the link or joint, and the problem.
    """
    try:
        root = ET.fromstring(xml_text)
    except ET.ParseError as exc:
        raise ModelError(source, f"malformed XML: {exc}") from exc
    masses: dict[str, float] = {}
    for link in root.iter("link"):
        name = link.get("name", "?")
        inertial = link.find("inertial")
        masses[name] = 0.0 if inertial is None else check_inertial(source, name, inertial)
    children: dict[str, list[str]] = {}
    moving: list[tuple[str, str, ET.Element]] = []
    for joint in root.iter("joint"):
        name = joint.get("name", "?")
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            continue
        children.setdefault(parent.get("link", ""), []).append(child.get("link", ""))
        if joint.get("type") in MOVING_JOINTS:
            moving.append((name, child.get("link", ""), joint))

    def carried(link: str, seen: set[str]) -> float:
        if link in seen:  # a loop: Pinocchio would not build it; do not recurse forever
            return 0.0
        seen.add(link)
        return masses.get(link, 0.0) + sum(carried(c, seen) for c in children.get(link, []))

    for name, child, joint in moving:
        where = f"joint {name!r}"
        if carried(child, set()) <= 0.0:
            raise ModelError(
                source,
                f"{where} moves link {child!r} and what it carries, which have zero mass "
                "(a moving link needs a mass > 0)",
            )
        limit = joint.find("limit")
        if limit is not None:
            lo, hi = limit.get("lower"), limit.get("upper")
            if lo is not None and hi is not None:
                lo_v = _number(source, where, "lower limit", lo)
                hi_v = _number(source, where, "upper limit", hi)
                if lo_v > hi_v:
                    raise ModelError(source, f"{where}: lower limit {lo_v} > upper limit {hi_v}")
            for key in ("effort", "velocity"):
                if limit.get(key) is not None:
                    val = _number(source, where, f"{key} limit", limit.get(key))
                    if val < 0.0:
                        raise ModelError(source, f"{where}: {key} limit {val} is negative")
    if model.nv:
        data = model.createData()
        M = pin.crba(model, data, pin.neutral(model))
        M = np.triu(M) + np.triu(M, 1).T
        eig = np.linalg.eigvalsh(M)
        smallest = float(eig[0])
        if not np.isfinite(smallest) or smallest <= M_Q_RCOND * float(eig[-1]):
            raise ModelError(
                source,
                f"the joint-space inertia M_q at the neutral pose is singular (smallest "
                f"eigenvalue {smallest:.3g} kg m^2): a joint moves no inertia about its axis",
            )


def rk4_spectral_radius(model: DeformationModel, dt: float) -> float:
    """Largest |eigenvalue| of the RK4 transition Phi(dt) of the deformation model."""
    phi, _ = model.transition(dt)
    return float(np.max(np.abs(np.linalg.eigvals(phi))))


#: M_q counts as singular when its smallest eigenvalue is below this times its largest.
M_Q_RCOND = 1e-12
#: Slack on the spectral radius: the Maxwell model's ∫F mode is exactly 1.
RK4_RADIUS_TOL = 1e-9


def check_rk4_stability(model: DeformationModel, dt: float) -> None:
    """Reject M_d, K_d, C_d for which the RK4 reference diverges at the period dt (s).

    The reference ``s+ = Phi s + Gamma F`` is stable when the spectral radius of Phi is at
    most 1 (the Maxwell model's integrator mode is exactly 1). For the Maxwell model the
    poles solve ``M_d s^2 + K_d C_d^-1 M_d s + K_d = 0`` (scalars: ``s^2 + (K/C) s +
    K/M = 0``); RK4 needs ``dt |s|`` inside its stability region (about 2.78 on the
    negative real axis, 2.83 on the imaginary one), e.g. roughly ``dt K_d / C_d < 2.78``
    when ``K_d / C_d`` dominates.

    Raises:
        ParameterError: named ``"deformation"``, with the radius, dt and the matrices.
    """
    radius = rk4_spectral_radius(model, dt)
    if not np.isfinite(radius) or radius > 1.0 + RK4_RADIUS_TOL:
        raise ParameterError(
            "deformation",
            model,
            f"its RK4 reference diverges at dt={dt} s (spectral radius {radius:.6g} > 1): "
            "lower K_d C_d^-1 dt or raise M_d (see docs/safety.md, stability map)",
        )


#: Largest accepted dt * (velocity feedback gain): explicit sampled feedback is unstable at 2.
VELOCITY_LOOP_LIMIT = 2.0


def check_velocity_loop(model: DeformationModel, G_v: np.ndarray | None, dt: float) -> None:
    """Reject a sampled endpoint-velocity feedback that is too fast for the period dt (s).

    The control law feeds the measured endpoint velocity back twice: through the model,
    ``ddx = -G_m dx + ...`` with ``G_m = -A_{dx,dx}`` (Maxwell ``M_d^-1 K_d C_d^-1 M_d``,
    Voigt ``M_d^-1 C_d``; 1/s), and through the IPL, ``G_v (dr_c - dr_e)``. Sampled and
    held over dt this is explicit Euler on ``dv = -(G_m + G_v) v``, unstable once
    ``dt rho(G_m + G_v) >= 2``. Required: ``dt rho(G_m + G_v) < 2``. The paper's sets
    (K_d/C_d = 50, 500, 250 1/s; G_v = 1000 1/s; dt = 1 ms) give 1.05, 1.5 and 1.25; on the
    finger K_d = 3000 N/m with C_d = 2 N s/m (3.5 with G_v) diverges even in free space.

    Args:
        G_v: The IPL velocity gain (m, m), 1/s, or None for nominal control.

    Raises:
        ParameterError: named ``"deformation"``, with dt rho and the limit.
    """
    n = model.dim
    gain = -model.A[n : 2 * n, n : 2 * n]
    if G_v is not None:
        gain = gain + np.asarray(G_v, dtype=float)
    rho = float(np.max(np.abs(np.linalg.eigvals(gain))))
    if not dt * rho < VELOCITY_LOOP_LIMIT:
        raise ParameterError(
            "deformation",
            model,
            f"its endpoint velocity feedback is too fast for dt={dt} s: dt * rho(G_m + G_v) = "
            f"{dt * rho:.4g} >= {VELOCITY_LOOP_LIMIT:g} (G_m = M_d^-1 K_d C_d^-1 M_d for "
            "Maxwell); lower K_d C_d^-1 or G_v (see docs/safety.md, stability map)",
        )


def endpoint_damping(model: DeformationModel) -> np.ndarray:
    """B_eff (N s/m): the coefficient of -dx in M_d ddx (Maxwell K_d C_d^-1 M_d, Voigt C_d,
    Zener 0), from the model's state matrix."""
    n = model.dim
    return -model.M_d @ model.A[n : 2 * n, n : 2 * n]


def check_contact_stability(model: DeformationModel, dt: float, contact_stiffness: float) -> None:
    """Reject a model too lightly damped for contact with a spring of contact_stiffness.

    A stiff contact k (N/m) seen through a force sensor sampled every dt (s) and held
    gains energy (for a sampled spring about ``k dt / 2`` N s/m of negative damping; Colgate
    and Schenkel, "Passivity of a class of sampled-data systems", 1997). The reference's own
    damping on the endpoint velocity must outweigh it:

        lambda_min(sym(B_eff)) >= k dt / 2,    B_eff = K_d C_d^-1 M_d (Maxwell).

    On the finger at 1 kHz against a 1e4 N/m wall this needs M_d K_d / C_d >= 5 N s/m per
    axis; the paper's sets give 25, 1000 and 500 N s/m. The stability map
    (``sim/studies/stability.py``, ``docs/safety.md``) shows the runs this rejects diverging or
    bouncing and no accepted run diverging.

    Raises:
        ParameterError: named ``"deformation"``, with B_eff's smallest eigenvalue and the bound.
    """
    B = endpoint_damping(model)
    b_min = float(np.linalg.eigvalsh(0.5 * (B + B.T))[0])
    need = 0.5 * contact_stiffness * dt
    if not b_min >= need:
        raise ParameterError(
            "deformation",
            model,
            f"too lightly damped for contact: endpoint damping {b_min:.4g} N s/m < "
            f"k dt / 2 = {need:.4g} N s/m (contact stiffness {contact_stiffness:g} N/m, "
            f"dt={dt} s); raise M_d K_d C_d^-1 (see docs/safety.md, stability map)",
        )


__all__ = [
    "INERTIA_KEYS",
    "check_contact_stability",
    "endpoint_damping",
    "check_inertial",
    "check_rk4_stability",
    "check_velocity_loop",
    "check_urdf_physics",
    "rk4_spectral_radius",
]
