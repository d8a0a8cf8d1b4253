"""Task registry: named presets, refused by name with the valid list when unknown.

Kept free of ``mujoco`` imports so that ``import reach`` can register the gymnasium ids
before the GL backend matters.
"""

from __future__ import annotations

from reach.sim.task import ArmTaskConfig, DMCTaskConfig, TaskSpec

TASKS: dict[str, TaskSpec] = {
    spec.name: spec
    for spec in (
        TaskSpec(
            name="reach-3dof",
            gym_id="reach/Reach3DoF-v0",
            description="Zhang et al. 2015: 3 revolute joints, Baxter-like links, 9 actions",
            config=ArmTaskConfig(),
        ),
        TaskSpec(
            name="reach-2dof",
            gym_id="reach/Reach2DoF-v0",
            description="Easier: 2 revolute joints, 6 actions",
            config=ArmTaskConfig(
                link_lengths=(0.5, 0.46),
                joint_limits=((-2.6, 2.6), (-2.5, 2.5)),
                max_steps=60,
            ),
        ),
        TaskSpec(
            name="dmc-reacher-easy",
            gym_id="reach/DMCReacherEasy-v0",
            description="dm_control suite reacher-easy (torque control, large target)",
            config=DMCTaskConfig(suite_task="easy"),
        ),
        TaskSpec(
            name="dmc-reacher-hard",
            gym_id="reach/DMCReacherHard-v0",
            description="dm_control suite reacher-hard (torque control, small target)",
            config=DMCTaskConfig(suite_task="hard"),
        ),
    )
}


class UnknownNameError(ValueError):
    """A registry lookup of a name that is not registered."""


def refuse_unknown(kind: str, name: str, valid: list[str]) -> UnknownNameError:
    """Build the error for an unknown registry name, listing the valid ones."""
    return UnknownNameError(f"unknown {kind} {name!r}; valid: {', '.join(sorted(valid))}")


def get_task(name: str) -> TaskSpec:
    """Return the preset for ``name`` or raise :class:`UnknownNameError` listing valid names."""
    try:
        return TASKS[name]
    except KeyError:
        raise refuse_unknown("task", name, list(TASKS)) from None


def task_names() -> list[str]:
    """Registered task names, in registration order."""
    return list(TASKS)
