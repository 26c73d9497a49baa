"""State layouts of the two attitude forms (model-spec sections 2 and 3).

The slices and indices are named once here; no other module indexes a state vector by number.
Compiled code reads the module-level ints and slices as compile-time constants.

Quaternion form (13 states, spec section 3): ``[p_W (3), v_B (3), q_WB (4), w_B (3)]``.
Euler form (12 states, spec section 2): ``[p_W (3), v_B (3), (roll, pitch, yaw) (3), w_B (3)]``.
With motor dynamics (docs/physics.md) one rotor speed [rad/s] per rotor follows the rigid-body
states of either form, from index :func:`n_body` on.
"""

from __future__ import annotations

from enum import IntEnum

from numba import njit

#: World position p_W [m] (NED), both forms.
P_W = slice(0, 3)
#: Body velocity v_B = (u, v, w) [m/s] (FRD), both forms.
V_B = slice(3, 6)

#: Quaternion form: attitude q_WB = (q0, q1, q2, q3), Hamilton, scalar first, body to world.
Q_WB = slice(6, 10)
#: Quaternion form: body angular velocity w_B = (p, q, r) [rad/s].
W_B_QUAT = slice(10, 13)
NX_QUAT = 13

#: Euler form: ZYX Euler angles (roll, pitch, yaw) [rad].
EULER = slice(6, 9)
#: Euler form: body angular velocity w_B = (p, q, r) [rad/s].
W_B_EULER = slice(9, 12)
NX_EULER = 12

# First indices of the blocks above (compiled code unpacks components as I_V + 1, ...).
#: x (north) of p_W; I_P + 2 is z (down).
I_P = P_W.start
#: u of v_B.
I_V = V_B.start
#: Quaternion form: q0 of q_WB.
I_Q = Q_WB.start
#: Quaternion form: p of w_B.
I_W_QUAT = W_B_QUAT.start
#: Euler form: roll; I_EULER + 1 is the pitch, I_EULER + 2 the yaw.
I_EULER = EULER.start
#: Euler form: p of w_B.
I_W_EULER = W_B_EULER.start
#: z (down) of p_W [m], both forms.
I_Z = I_P + 2
#: Euler form: the pitch angle [rad].
I_PITCH = I_EULER + 1


class AttitudeModel(IntEnum):
    """Which attitude parametrization the state vector uses (integer codes for compiled code)."""

    QUATERNION = 0
    EULER = 1


#: The integer codes, for comparisons inside compiled code.
QUAT_CODE = int(AttitudeModel.QUATERNION)
EULER_CODE = int(AttitudeModel.EULER)


def state_size(model: AttitudeModel) -> int:
    """Number of states of ``model``."""
    return NX_QUAT if model is AttitudeModel.QUATERNION else NX_EULER


def w_b_slice(model: AttitudeModel) -> slice:
    """Slice of the body angular velocity for ``model``."""
    return W_B_QUAT if model is AttitudeModel.QUATERNION else W_B_EULER


@njit(cache=True, inline="always")
def n_body(model: int) -> int:
    """Rigid-body states of the form with code ``model`` (13 or 12): where motor states begin."""
    return NX_QUAT if model == QUAT_CODE else NX_EULER

