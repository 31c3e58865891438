"""Physics checks of a robot description, and the RK4 stability check of a model.

Pinocchio's URDF parser accepts descriptions no robot can have, some silently: a negative
mass, a zero joint axis, and a mass of ``nan`` or ``abc`` (urdfdom prints an error on
stderr and Pinocchio builds the link with zero mass). A controller built on such a model
computes garbage (a singular M_q gives non-finite torques). :func:`check_urdf_physics` is
the one set of robot-file checks: :meth:`RobotModel.from_urdf`, ``load_robot``, every
``RobotSpec`` and every arm scenario run it. It checks only what moves in the built model:
the links carried by a moving joint that is not locked (a link fixed to the world, or a
base that never moves, may carry any placeholder inertia). Errors are a
:class:`ModelError` naming the file, the element (``link 'x'``, ``joint 'y'``) and the
value:

- every moving link's ``<inertial>``: mass and the six inertia entries are numbers and
  finite; mass >= 0; the inertia about the COM is positive semi-definite;
- every moving joint: a non-zero, numeric axis; it moves some mass (the links it
  carries weigh > 0); its limits are numbers and ordered (lower <= upper, effort and
  velocity >= 0); ``<dynamics damping friction>`` are numbers >= 0;
- every ``<transmission>`` of a joint in the model: ``<mechanicalReduction>`` and
  ``<rotorInertia>`` are numbers, the rotor inertia >= 0;
- the joint-space inertia ``M_q`` (CRBA with the armature) at the neutral configuration is
  positive definite (smallest eigenvalue > 1e-12 times the largest).

Physically doubtful but simulable values are a :class:`ModelWarning`: principal moments
that violate the triangle inequality ``I_a + I_b >= I_c`` (a rigid body's satisfy it; the
Allegro hand's 10 g links do not), and an inertia without mass (Bolt's feet).

Of the 69 files of example-robot-data 6.0, Pinocchio builds 68; 65 pass (6 of them with
warnings); 3 are rejected, each for a reason that makes the dynamics wrong: Romeo's
finger links move with zero mass, Romeo LAAS-small's hip inertia is not positive
semi-definite, iCub's M_q is singular.

The one opt-out, named in every error message: ``check_physics=False`` (on
``RobotModel.from_urdf``, ``load_robot``, ``RobotSpec`` and ``ArmScenario``;
``maxwell-sim run --no-physics-checks``) loads the file unchecked.

:func:`check_rk4_stability` checks that the reference model integrated by RK4 at the
control period does not blow up, :func:`check_velocity_loop` that the sampled endpoint
velocity feedback is not too fast for the period (both run by the controller), and
:func:`check_contact_stability` that the model damps a stiff contact enough (run by the
safety guard). The stability map in ``sim/studies/stability.py`` and ``docs/safety.md`` shows
where each matters.
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterable

import numpy as np
import pinocchio as pin

from .deformation import DeformationModel
from .exceptions import ModelError, ModelWarning, ParameterError

INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
MOVING_JOINTS = ("revolute", "continuous", "prismatic", "planar", "floating")
#: Relative tolerance of the inertia checks (URDF values are often printed with 4-6 digits).
INERTIA_RTOL = 1e-6
#: Moments below this are zero (kg m^2): round-off in files (1e-22, 1e-35) is not an error.
INERTIA_ATOL = 1e-12
#: The opt-out, appended to every error of :func:`check_urdf_physics`.
OPT_OUT = (
    "to load the file unchecked pass check_physics=False (RobotModel.from_urdf, load_robot, "
    "RobotSpec, ArmScenario) or `maxwell-sim run --no-physics-checks`"
)


def _fail(source: str, where: str, problem: str, value=None) -> ModelError:
    return ModelError(source, f"{where}: {problem} ({OPT_OUT})", element=where, value=value)


def _number(source: str, where: str, what: str, text: str | None) -> float:
    if text is None:
        raise _fail(source, where, f"{what} is missing")
    try:
        x = float(text)
    except ValueError:
        raise _fail(source, where, f"{what} {text!r} is not a number", text) from None
    if not np.isfinite(x):
        raise _fail(source, where, f"{what} {text!r} is not finite", text)
    return x


def check_inertial(source: str, link: str, inertial: ET.Element) -> float:
    """Check one ``<inertial>`` element; return its mass, kg (warns on the triangle
    inequality, raises :class:`ModelError` on the rest)."""
    where = f"link {link!r}"
    mass_el = inertial.find("mass")
    mass = _number(source, where, "mass", None if mass_el is None else mass_el.get("value"))
    if mass < 0.0:
        raise _fail(source, where, f"mass {mass} kg is negative", mass)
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
        raise _fail(
            source,
            where,
            f"inertia is not positive semi-definite (principal moments {moments.tolist()} kg m^2)",
            moments.tolist(),
        )
    a, b, c = moments
    if a + b < c - tol:
        warnings.warn(
            ModelWarning(
                f"{source}: {where}: inertia violates the triangle inequality (principal "
                f"moments {moments.tolist()} kg m^2: {a:.6g} + {b:.6g} < {c:.6g}); "
                "simulated as given"
            ),
            stacklevel=3,
        )
    if mass == 0.0 and moments[-1] > tol:
        warnings.warn(
            ModelWarning(
                f"{source}: {where}: zero mass with a non-zero inertia "
                f"({moments.tolist()} kg m^2); simulated as given"
            ),
            stacklevel=3,
        )
    return mass


def _check_transmissions(root: ET.Element, model: pin.Model, source: str) -> None:
    for trans in root.findall("transmission"):
        joint = trans.find("joint")
        name = None if joint is None else joint.get("name")
        if name is None or not model.existJointName(name):
            continue
        where = f"transmission of joint {name!r}"
        for el in (trans, trans.find("actuator")):
            if el is None:
                continue
            red = el.findtext("mechanicalReduction")
            if red is not None:
                _number(source, where, "mechanicalReduction", red.strip())
            rotor = el.findtext("rotorInertia")
            if rotor is not None:
                val = _number(source, where, "rotorInertia", rotor.strip())
                if val < 0.0:
                    raise _fail(source, where, f"rotorInertia {val} kg m^2 is negative", val)


def urdf_tree(xml_text: str, source: str = "<urdf string>") -> ET.Element:
    """The element tree of URDF text with every tag as urdfdom (Pinocchio's URDF parser,
    on TinyXML, which knows no namespaces) names it: an element of the default namespace
    (``<robot xmlns="...">``) by its local name, a prefixed one as ``prefix:local`` (not a
    URDF element then); the checks see what Pinocchio builds.

    Raises:
        ModelError: the text is not well-formed XML.
    """
    parser = ET.XMLPullParser(events=("start-ns", "start"))
    try:
        parser.feed(xml_text)
        parser.close()
    except ET.ParseError as exc:
        raise ModelError(source, f"malformed XML: {exc}") from exc
    prefixes: dict[str, str] = {}  # namespace URI -> the prefix the text gives it
    root = None
    for event, item in parser.read_events():
        if event == "start-ns":
            prefixes.setdefault(item[1], item[0])
        elif root is None:
            root = item
    for element in root.iter():
        if element.tag.startswith("{"):
            uri, _, local = element.tag[1:].partition("}")
            prefix = prefixes.get(uri, "")
            element.tag = f"{prefix}:{local}" if prefix else local
    return root


def check_urdf_physics(
    xml_text: str,
    model: pin.Model | None,
    source: str = "urdf",
    locked_joints: Iterable[str] = (),
) -> None:
    """Reject a URDF whose moving links or joints are not physical (see the module).

    Args:
        xml_text: The URDF text (already known to be well-formed XML).
        model: The Pinocchio model built from it (with its armature set), before locking;
            None when Pinocchio could not build it (the XML checks then say why).
        source: File name (or ``"<urdf string>"``) for the error messages.
        locked_joints: Joints that will be locked (they do not make their links move).

    Raises:
        ModelError: naming ``source``, the link or joint, the value and the opt-out.

    Warns:
        ModelWarning: an inertia violates the triangle inequality.
    """
    root = urdf_tree(xml_text, source)
    locked = set(locked_joints)
    # the robot's own links and joints, as urdfdom reads them (not a <gazebo> block's)
    links = {link.get("name", "?"): link for link in root.findall("link")}
    children: dict[str, list[str]] = {}
    parent_joint: dict[str, ET.Element] = {}
    parent_link: dict[str, str] = {}
    moving: list[tuple[str, str, ET.Element]] = []
    for joint in root.findall("joint"):
        name = joint.get("name", "?")
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            continue
        p, c = parent.get("link", ""), child.get("link", "")
        children.setdefault(p, []).append(c)
        parent_joint[c], parent_link[c] = joint, p
        if joint.get("type") in MOVING_JOINTS and name not in locked:
            moving.append((name, c, joint))
    moving_names = {m[0] for m in moving}

    def moves(link: str) -> bool:
        seen: set[str] = set()
        while link in parent_joint and link not in seen:
            seen.add(link)
            if parent_joint[link].get("name") in moving_names:
                return True
            link = parent_link[link]
        return False

    masses: dict[str, float] = {}
    for name, link in links.items():
        inertial = link.find("inertial")
        if inertial is None:
            masses[name] = 0.0
        elif moves(name):
            masses[name] = check_inertial(source, name, inertial)
        else:
            masses[name] = 0.0  # never moves: its inertia does not enter the dynamics

    def carried(link: str, seen: set[str]) -> float:
        if link in seen:  # a loop: Pinocchio would not build it; do not recurse forever
            return 0.0
        seen.add(link)
        return masses.get(link, 0.0) + sum(carried(c, seen) for c in children.get(link, []))

    efforts: dict[str, float] = {}  # a moving joint's effort limit, N m or N, when given
    for name, child, joint in moving:
        where = f"joint {name!r}"
        if joint.get("type") in ("revolute", "continuous", "prismatic"):
            axis_el = joint.find("axis")
            text = "1 0 0" if axis_el is None else axis_el.get("xyz", "1 0 0")
            parts = text.split()
            axis = [_number(source, where, "axis component", t) for t in parts]
            if len(axis) != 3:
                raise _fail(source, where, f"axis {text!r} needs three numbers", text)
            if np.linalg.norm(axis) <= 1e-12:
                raise _fail(source, where, f"axis {text!r} is zero", text)
        dyn = joint.find("dynamics")
        if dyn is not None:
            for key in ("damping", "friction"):
                if dyn.get(key) is not None:
                    val = _number(source, where, f"dynamics {key}", dyn.get(key))
                    if val < 0.0:
                        raise _fail(source, where, f"dynamics {key} {val} is negative", val)
        if carried(child, set()) <= 0.0:
            raise _fail(
                source,
                where,
                f"moves link {child!r} and what it carries, which have zero mass "
                "(a moving link needs a mass > 0)",
                0.0,
            )
        limit = joint.find("limit")
        if limit is not None:
            lo, hi = limit.get("lower"), limit.get("upper")
            if lo is not None and hi is not None:
                lo_v = _number(source, where, "lower limit", lo)
                hi_v = _number(source, where, "upper limit", hi)
                if lo_v > hi_v:
                    raise _fail(
                        source, where, f"lower limit {lo_v} > upper limit {hi_v}", (lo_v, hi_v)
                    )
            for key in ("effort", "velocity"):
                if limit.get(key) is not None:
                    val = _number(source, where, f"{key} limit", limit.get(key))
                    if val < 0.0:
                        raise _fail(source, where, f"{key} limit {val} is negative", val)
                    if key == "effort":
                        efforts[name] = val
    unpowered = sorted(n for n, e in efforts.items() if e == 0.0)
    if unpowered and len(unpowered) < len(moving):
        raise _fail(
            source,
            f"joints {unpowered}",
            "effort limit 0 where other moving joints have one: these joints could not be "
            "driven (the guard and the plant clip their torque to 0 N m); give their "
            "effort, or 0 on every joint for no limits",
            {n: efforts[n] for n in unpowered},
        )
    if model is None:
        return
    _check_transmissions(root, model, source)
    if model.nv:
        data = model.createData()
        M = pin.crba(model, data, pin.neutral(model))
        M = np.triu(M) + np.triu(M, 1).T
        keep = _unlocked_indices(model, locked)
        M = M[np.ix_(keep, keep)]
        eig = np.linalg.eigvalsh(M) if len(keep) else np.ones(1)
        smallest = float(eig[0])
        if not np.isfinite(smallest) or smallest <= M_Q_RCOND * float(eig[-1]):
            raise _fail(
                source,
                "M_q",
                f"the joint-space inertia M_q at the neutral pose is singular (smallest "
                f"eigenvalue {smallest:.3g} kg m^2): a joint moves no inertia about its axis",
                smallest,
            )


def _unlocked_indices(model: pin.Model, locked: set[str]) -> list[int]:
    out: list[int] = []
    for j in range(1, model.njoints):
        if model.names[j] in locked:
            continue
        jm = model.joints[j]
        out.extend(range(jm.idx_v, jm.idx_v + jm.nv))
    return out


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
