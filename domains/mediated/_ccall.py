"""Chipmunk's substep loops in compiled code: numba calling the engine's C functions directly.

An action is 10 engine steps (a turn 80) plus a force or torque before each pushed one and a
read of both bodies after; through cffi each of those calls adds its Python call and argument
conversion to the C work. Here one numba call makes a whole push or turn.

The C functions are reached by address (``ffi.addressof(lib, name)`` of pymunk's own cffi
module: the very functions that the cffi path and pymunk's public methods call) and called
through small numba intrinsics that declare their C signatures; Chipmunk's handles travel as
integers. A ``cpVect`` argument or result (two doubles by value) is declared as LLVM's
``{double, double}``, which the System V x86-64 and AAPCS64 calling conventions pass in two
floating-point registers exactly like C does; on other platforms (Windows, 32-bit) this module
declares itself unavailable. :func:`available` also checks, once per process, that a probe
episode of pushes and turns gives bit-identical bodies through both paths, so a mismatch means
the cffi path, never a different trajectory.
"""

from __future__ import annotations

import platform
import sys

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

_I8P = ir.IntType(8).as_pointer()
_D = ir.DoubleType()
_VECT = ir.LiteralStructType([_D, _D])

#: Order of the function addresses in the table that the kernels take.
FUNCTIONS = (
    "cpSpaceStep",
    "cpBodyApplyForceAtWorldPoint",
    "cpBodyLocalToWorld",
    "cpBodyGetPosition",
    "cpBodyGetAngle",
    "cpBodySetTorque",
    "cpPivotJointNew2",
    "cpSpaceAddConstraint",
    "cpConstraintSetMaxBias",
    "cpSpaceRemoveConstraint",
    "cpConstraintFree",
)
_STEP, _APPLY, _TO_WORLD, _POSITION, _ANGLE, _TORQUE = 0, 1, 2, 3, 4, 5
_PIVOT, _ADD_CONSTRAINT, _MAX_BIAS, _REMOVE_CONSTRAINT, _FREE_CONSTRAINT = 6, 7, 8, 9, 10


def _vect(builder, x, y):
    return builder.insert_value(builder.insert_value(ir.Constant(_VECT, ir.Undefined), x, 0), y, 1)


def _pair(context, builder, signature, vect):
    items = [builder.extract_value(vect, 0), builder.extract_value(vect, 1)]
    return context.make_tuple(builder, signature.return_type, items)


def _fn(builder, address, ret, args):
    return builder.inttoptr(address, ir.FunctionType(ret, args).as_pointer())


@intrinsic
def _call_pd(typingctx, fn, p, d):
    """void f(void *, double): cpSpaceStep, cpBodySetTorque, cpConstraintSetMaxBias."""

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], ir.VoidType(), [_I8P, _D])
        builder.call(f, [builder.inttoptr(args[1], _I8P), args[2]])
        return context.get_dummy_value()

    return types.void(types.uintp, types.uintp, types.float64), codegen


@intrinsic
def _call_p(typingctx, fn, p):
    """void f(void *): cpConstraintFree."""

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], ir.VoidType(), [_I8P])
        builder.call(f, [builder.inttoptr(args[1], _I8P)])
        return context.get_dummy_value()

    return types.void(types.uintp, types.uintp), codegen


@intrinsic
def _call_pp(typingctx, fn, p, q):
    """void *f(void *, void *) (result dropped): cpSpaceAdd/RemoveConstraint."""

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], _I8P, [_I8P, _I8P])
        builder.call(f, [builder.inttoptr(args[1], _I8P), builder.inttoptr(args[2], _I8P)])
        return context.get_dummy_value()

    return types.void(types.uintp, types.uintp, types.uintp), codegen


@intrinsic
def _call_pvv(typingctx, fn, p, ax, ay, bx, by):
    """void f(void *, cpVect, cpVect): cpBodyApplyForceAtWorldPoint."""

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], ir.VoidType(), [_I8P, _VECT, _VECT])
        builder.call(f, [builder.inttoptr(args[1], _I8P), _vect(builder, args[2], args[3]),
                         _vect(builder, args[4], args[5])])  # fmt: skip
        return context.get_dummy_value()

    sig = types.void(types.uintp, types.uintp, *([types.float64] * 4))
    return sig, codegen


@intrinsic
def _call_ppvv(typingctx, fn, p, q, ax, ay, bx, by):
    """void *f(void *, void *, cpVect, cpVect): cpPivotJointNew2."""

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], _I8P, [_I8P, _I8P, _VECT, _VECT])
        bodies = [builder.inttoptr(args[1], _I8P), builder.inttoptr(args[2], _I8P)]
        anchors = [_vect(builder, args[3], args[4]), _vect(builder, args[5], args[6])]
        out = builder.call(f, bodies + anchors)
        return builder.ptrtoint(out, context.get_value_type(types.uintp))

    sig = types.uintp(types.uintp, types.uintp, types.uintp, *([types.float64] * 4))
    return sig, codegen


@intrinsic
def _call_v_pv(typingctx, fn, p, x, y):
    """cpVect f(void *, cpVect): cpBodyLocalToWorld."""

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], _VECT, [_I8P, _VECT])
        out = builder.call(f, [builder.inttoptr(args[1], _I8P), _vect(builder, args[2], args[3])])
        return _pair(context, builder, signature, out)

    sig = types.UniTuple(types.float64, 2)(types.uintp, types.uintp, types.float64, types.float64)
    return sig, codegen


@intrinsic
def _call_v_p(typingctx, fn, p):
    """cpVect f(void *): cpBodyGetPosition."""

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], _VECT, [_I8P])
        out = builder.call(f, [builder.inttoptr(args[1], _I8P)])
        return _pair(context, builder, signature, out)

    return types.UniTuple(types.float64, 2)(types.uintp, types.uintp), codegen


@intrinsic
def _call_d_p(typingctx, fn, p):
    """double f(void *): cpBodyGetAngle."""

    def codegen(context, builder, signature, args):
        f = _fn(builder, args[0], _D, [_I8P])
        return builder.call(f, [builder.inttoptr(args[1], _I8P)])

    return types.float64(types.uintp, types.uintp), codegen


@njit(cache=True)
def _read(fp, disc, hook):
    dx, dy = _call_v_p(fp[_POSITION], disc)
    hx, hy = _call_v_p(fp[_POSITION], hook)
    return dx, dy, hx, hy, _call_d_p(fp[_ANGLE], hook)


@njit(cache=True)
def push(fp, space, disc, hook, pushed, lx, ly, fx, fy, n_push, n_settle, dt):
    """``TablePhysics._run``'s loop, then ``TablePhysics.read``: the same C calls in the same
    order. Returns (dx, dy, hx, hy, hook angle)."""
    for _ in range(n_push):
        wx, wy = _call_v_pv(fp[_TO_WORLD], pushed, lx, ly)
        _call_pvv(fp[_APPLY], pushed, fx, fy, wx, wy)
        _call_pd(fp[_STEP], space, dt)
    for _ in range(n_settle):
        _call_pd(fp[_STEP], space, dt)
    return _read(fp, disc, hook)


@njit(cache=True)
def turn(fp, space, static, disc, hook, lx, ly, torque, n_push, n_settle, h):
    """``TablePhysics._turn``'s fast path, then ``TablePhysics.read``."""
    ax, ay = _call_v_pv(fp[_TO_WORLD], hook, lx, ly)
    pin = _call_ppvv(fp[_PIVOT], static, hook, ax, ay, lx, ly)
    _call_pp(fp[_ADD_CONSTRAINT], space, pin)
    for _ in range(n_push):
        _call_pd(fp[_TORQUE], hook, torque)
        _call_pd(fp[_STEP], space, h)
    _call_pd(fp[_MAX_BIAS], pin, 0.0)
    for _ in range(n_settle):
        _call_pd(fp[_STEP], space, h)
    _call_pp(fp[_REMOVE_CONSTRAINT], space, pin)
    _call_p(fp[_FREE_CONSTRAINT], pin)
    return _read(fp, disc, hook)


def _supported_platform() -> bool:
    machine = platform.machine().lower()
    return (
        sys.platform != "win32"
        and sys.maxsize > 2**32
        and machine in ("x86_64", "amd64", "aarch64", "arm64")
    )


def table(ffi, lib):
    """The address table for :func:`push` and :func:`turn`, or None where they cannot run
    (``physics._compiled_table`` keeps the one a probe accepted)."""
    if not (_supported_platform() and all(hasattr(lib, name) for name in FUNCTIONS)):
        return None
    return np.array([address(ffi, ffi.addressof(lib, n)) for n in FUNCTIONS], dtype=np.uint64)


def address(ffi, handle) -> int:
    """A cffi pointer as the integer the kernels take."""
    return int(ffi.cast("uintptr_t", handle))
