"""Compiled per-tick kernels of the robot's model, generated from the plant.

A robot's plant (the URDF `model.robot.Robot` loads) is converted to a symbolic plant
(`MultibodyPlant.ToSymbolic()`) whose joint angles and link scales are
variables; Drake computes the mass matrix, gravity, bias term, the feet's
positions, orientations and Jacobians as expressions, which sympy reduces
(common subexpressions) and prints as Python that numba compiles. Nothing is
retyped: a URDF change changes the expressions. The generated module is kept
in a cache folder under a name made of the robot's name and a hash of what it
was generated from (the URDF, the robot file's names, this file, Drake's
version), so a stale module is never loaded and each robot has its own.

Layout of `mass_terms(q, p, out)` (station order for every index; `q` the
station positions (7), `p` the link scales of `parameter_vector`, `out` of
size `TERMS_SIZE`):

- `M` (7 x 7, row-major), the mass matrix (kg, kg·m, kg·m²);
- `TAU_G` (7), gravity generalized forces (N, N·m);
- `FOOT_P` (2 x 2), each foot's [x, z] relative to the hip (m);
- `FOOT_J` (2 x 2 x 7), each foot's translational Jacobian (rows x, z);
- `FOOT_AXIS` (2 x 2), each foot frame's +z axis in the world, [x, z];
- `FOOT_W` (2 x 7), each foot's angular-velocity Jacobian about +y.

`bias_terms(q, v, p, out)` gives `C v` (7, N and N·m; Drake's bias term) and
each foot's J̇v ([x, z], m/s²), of size `BIAS_SIZE`. The module's `KEY` is
its `kernel_key`: what compiles over a robot's kernels is cached by it.

The hip's position does not enter any of these (the boom's joints are
prismatic), so they are generated with the hip at the origin.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import logging
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from saurian_drake.model.jit import cache_dir
from saurian_drake.model.robot import PARTS, ModelParameters, Robot, load_robot

log = logging.getLogger(__name__)

NUM_V = 7  # the station's coordinates: the boom's three, the four joints
# Offsets into mass_terms' output.
M = slice(0, 49)
TAU_G = slice(49, 56)
FOOT_P = slice(56, 60)
FOOT_J = slice(60, 88)
FOOT_AXIS = slice(88, 92)
FOOT_W = slice(92, 106)
TERMS_SIZE = 106
# Offsets into bias_terms' output.
CV = slice(0, 7)
FOOT_JDOT_V = slice(7, 11)
BIAS_SIZE = 11

def parameter_vector(parameters: ModelParameters | None = None) -> np.ndarray:
    """The kernels' `p`: [mass, inertia] scale of each part, in field order."""
    return np.array((parameters or ModelParameters()).key(), dtype=float).ravel()


def kernels_dir() -> Path:
    """Where the generated kernels live (in the project's cache)."""
    return cache_dir() / "kernels"


def kernel_key(robot: Robot | str | None = None, urdf: str | None = None) -> str:
    """Hash of everything the generated code depends on: the robot's URDF
    (or `urdf`, a text that replaces it), its roles' names, this file and
    Drake's version."""
    import pydrake  # the package, for its version only

    robot = load_robot(robot)
    digest = hashlib.sha256()
    digest.update((urdf if urdf is not None else robot.urdf_text()).encode())
    digest.update(repr((robot.station_joints, robot.foot_bodies, robot.part_links)).encode())
    digest.update(Path(__file__).read_bytes())
    digest.update(str(getattr(pydrake, "__version__", "")).encode())
    return digest.hexdigest()[:16]


def _symbolic_plant(robot: Robot, urdf: str):
    """The plant, symbolic, with q, v and link scales as variables."""
    # Here: the symbolic plant is built only when the kernels are generated
    # (a cache miss), not on every import.
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import (
        JacobianWrtVariable,
        RotationalInertia_,
        SpatialInertia_,
    )
    from pydrake.symbolic import Expression, Variable

    plant = MultibodyPlant(time_step=0.0)
    (instance,) = Parser(plant).AddModelsFromString(urdf, "urdf")
    plant.Finalize()
    nominal = plant.CreateDefaultContext()
    symbolic = plant.ToSymbolic()
    context = symbolic.CreateDefaultContext()

    q_vars = [Variable(f"q{i}") for i in range(NUM_V)]
    v_vars = [Variable(f"v{i}") for i in range(NUM_V)]
    p_vars = [Variable(f"p{i}") for i in range(2 * len(PARTS))]
    q = np.array([Expression(0.0)] * plant.num_positions(), dtype=object)
    v = np.array([Expression(0.0)] * plant.num_velocities(), dtype=object)
    v_index = []
    for i, name in enumerate(robot.station_joints):
        joint = plant.GetJointByName(name)
        if joint.num_positions() != 1 or joint.num_velocities() != 1:
            raise ValueError(f"joint {name!r} must have one coordinate")
        if i >= 2:  # the hip's x and z do not enter; they stay at 0
            q[joint.position_start()] = q_vars[i]
        v[joint.velocity_start()] = v_vars[i]
        v_index.append(joint.velocity_start())
    symbolic.SetPositions(context, q)
    symbolic.SetVelocities(context, v)

    # Each part's mass and rotational inertia (about the centre of mass)
    # scaled by its variables, as `Robot.urdf_text` scales the URDF.
    for index in plant.GetBodyIndices(instance):
        body = plant.get_body(index)
        if robot.part_of(body.name()) is None:
            continue
        part = PARTS.index(robot.part_of(body.name()))
        s_mass, s_inertia = p_vars[2 * part], p_vars[2 * part + 1]
        spatial = body.CalcSpatialInertiaInBodyFrame(nominal)
        com = spatial.get_com()
        central = spatial.Shift(com).CalcRotationalInertia().CopyToFullMatrix3()
        scaled = np.array([[Expression(value) * s_inertia for value in row] for row in central])
        inertia = RotationalInertia_[Expression](
            scaled[0, 0], scaled[1, 1], scaled[2, 2], scaled[0, 1], scaled[0, 2], scaled[1, 2]
        )
        symbolic.get_body(index).SetSpatialInertiaInBodyFrame(
            context,
            SpatialInertia_[Expression].MakeFromCentralInertia(
                spatial.get_mass() * s_mass, np.array([Expression(c) for c in com]), inertia
            ),
        )

    world = symbolic.world_frame()
    feet = [symbolic.GetFrameByName(name) for name in robot.foot_bodies]
    kV = JacobianWrtVariable.kV
    station = np.array(v_index)

    mass = symbolic.CalcMassMatrix(context)[np.ix_(station, station)]
    gravity = symbolic.CalcGravityGeneralizedForces(context)[station]
    terms = list(mass.ravel()) + list(gravity)
    for frame in feet:
        p = symbolic.CalcPointsPositions(context, frame, np.zeros((3, 1)), world)
        terms += [p[0, 0], p[2, 0]]
    for frame in feet:
        J = symbolic.CalcJacobianTranslationalVelocity(
            context, kV, frame, np.zeros(3), world, world
        )
        terms += list(J[[0, 2]][:, station].ravel())
    for frame in feet:
        R = symbolic.CalcRelativeRotationMatrix(context, world, frame).matrix()
        terms += [R[0, 2], R[2, 2]]
    for frame in feet:
        Jw = symbolic.CalcJacobianAngularVelocity(context, kV, frame, world, world)
        terms += list(Jw[1][station])
    assert len(terms) == TERMS_SIZE

    bias = list(symbolic.CalcBiasTerm(context)[station])
    for frame in feet:
        a = symbolic.CalcBiasTranslationalAcceleration(
            context, kV, frame, np.zeros(3), world, world
        )
        bias += [a[0, 0], a[2, 0]]
    assert len(bias) == BIAS_SIZE
    return (q_vars, v_vars, p_vars), terms, bias


def _python_function(name, arguments, variables, expressions) -> str:
    """Source of one njit function writing `expressions` into `out`."""
    # Here: sympy (heavy) only when the kernels are generated, a cache miss.
    import sympy
    from pydrake.symbolic import Expression, to_sympy
    from sympy.printing.pycode import PythonCodePrinter

    memo = {}
    lines = ["@numba.njit(cache=True, fastmath=False, error_model='numpy')"]
    lines.append(f"def {name}({', '.join(arguments)}, out):")
    for argument, group in zip(arguments, variables):
        for i, var in enumerate(group):
            symbol = sympy.Symbol(f"{argument}_{i}")
            memo[var.get_id()] = symbol
            memo[symbol] = var
            lines.append(f"    {argument}_{i} = {argument}[{i}]")
    converted = [
        to_sympy(e if isinstance(e, Expression) else Expression(float(e)), memo=memo)
        for e in expressions
    ]
    replacements, reduced = sympy.cse(converted, symbols=sympy.numbered_symbols("t"))
    printer = PythonCodePrinter({"standard": "python3", "fully_qualified_modules": True})
    for symbol, value in replacements:
        lines.append(f"    {symbol} = {printer.doprint(value)}")
    for i, value in enumerate(reduced):
        lines.append(f"    out[{i}] = {printer.doprint(value)}")
    return "\n".join(lines) + "\n"


def generate_source(robot: Robot | str | None = None, urdf: str | None = None) -> str:
    """The Python source of a robot's kernels (`urdf`, if given, replaces its URDF)."""
    robot = load_robot(robot)
    urdf = urdf if urdf is not None else robot.urdf_text()
    (q, v, p), terms, bias = _symbolic_plant(robot, urdf)
    # Unused unpackings (the hip's q, for one) are harmless; numba drops them.
    key = kernel_key(robot, urdf)
    header = (
        f'"""Generated by saurian_drake.model.kernels (key {key}); do not edit."""\n\n'
        f"import math\n\nimport numba\n\nKEY = {key!r}\n\n\n"
    )
    return (
        header
        + _python_function("mass_terms", ("q", "p"), (q, p), terms)
        + "\n\n"
        + _python_function("bias_terms", ("q", "v", "p"), (q, v, p), bias)
    )


def _warm(module) -> None:
    """Compiles (or loads) what a control tick calls."""
    module.mass_terms(np.zeros(NUM_V), parameter_vector(), np.empty(TERMS_SIZE))
    module.bias_terms(np.zeros(NUM_V), np.zeros(NUM_V), parameter_vector(), np.empty(BIAS_SIZE))


def load_kernels(robot: Robot | str | None = None, urdf: str | None = None):
    """The compiled kernels' module of a robot (the default robot unless
    named; `urdf`, if given, replaces its URDF, e.g. a variant's geometry).

    Generates the source the first time (a few seconds) and lets numba cache
    the machine code beside it; later processes load both from the cache.
    """
    return _load_kernels(load_robot(robot), urdf)


@functools.lru_cache(maxsize=None)
def _load_kernels(robot: Robot, urdf: str | None):
    urdf = urdf if urdf is not None else robot.urdf_text()
    key = kernel_key(robot, urdf)
    folder = kernels_dir()
    path = folder / f"kernels_{key}.py"
    start = time.perf_counter()
    generated = not path.exists()
    if generated:
        log.info("generating %s's kernels into %s", robot.name, path)
        source = generate_source(robot, urdf)
        folder.mkdir(parents=True, exist_ok=True)
        # Atomic: another process may be generating the same file.
        with tempfile.NamedTemporaryFile("w", dir=folder, suffix=".tmp", delete=False) as f:
            f.write(source)
        os.chmod(f.name, 0o644)
        os.replace(f.name, path)
    generate_s = time.perf_counter() - start
    name = f"saurian_drake_kernels_{key}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    start = time.perf_counter()
    _warm(module)
    if generated:
        log.info(
            "generated the model's kernels in %.1f s and compiled them in %.1f s",
            generate_s,
            time.perf_counter() - start,
        )
    return module
