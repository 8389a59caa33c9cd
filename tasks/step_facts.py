"""What every episode runner keeps from the env's info dict, observation by observation (issue 34's episode
seam, its "records" half): the factory's phase and contact columns, the evaluator's per-step records and
`tacsim rollout`'s phases are read here once, so the three cannot drift apart in what they call contact.

An episode's facts cover its observations 0..N (the reset's and one after each step); `touching` is the
per-step list `tasks.outcome.failure_reason` reads (observations 1..N).
"""

from __future__ import annotations

from tasks.outcome import failure_reason

# N: the held object (or tool) on the environment, above PyBullet's resting-contact jitter. The grasped part
# presses on the gel in almost every frame, so "in contact versus free space" is defined by this force.
ENV_CONTACT_N = 0.05


class StepFacts:
    """Per-observation readings of the env's info (raw floats; a missing force reads 0 N).

    phase, phase_index: the task's phase name and index; ft_force_n: the held part's force on the world;
    gel_force_n: the gel's normal force; tactile_in_contact, gel_contact: the sensor's two contact flags;
    lateral_error_mm: the part's distance from the target's axis, kept only if the task reports it at reset
    (insertion-type tasks; None where a later info lacks it).
    """

    def __init__(self, info: dict):
        self.phase: list[str] = []
        self.phase_index: list[int] = []
        self.ft_force_n: list[float] = []
        self.gel_force_n: list[float] = []
        self.tactile_in_contact: list[bool] = []
        self.gel_contact: list[bool] = []
        self.lateral_error_mm: list[float | None] | None = [] if "lateral_error_mm" in info else None
        self.last_info = info
        self.add(info)

    def add(self, info: dict) -> None:
        """Read one observation's info (the reset's is read by the constructor)."""
        self.last_info = info
        self.phase.append(info["phase"])
        self.phase_index.append(int(info["phase_index"]))
        self.ft_force_n.append(_force(info.get("ft_force_n")))
        self.gel_force_n.append(_force(info["tactile_normal_force_n"]))
        self.tactile_in_contact.append(bool(info["tactile_in_contact"]))
        self.gel_contact.append(bool(info["gel_contact"]))
        if self.lateral_error_mm is not None:
            v = info.get("lateral_error_mm")
            self.lateral_error_mm.append(None if v is None else float(v))

    @property
    def env_contact(self) -> list[bool]:
        """Per observation: the held part touching the world (ft_force_n above ENV_CONTACT_N)."""
        return [f > ENV_CONTACT_N for f in self.ft_force_n]

    @property
    def touching(self) -> list[bool]:
        """Per step (observations 1..N): the gel touched something."""
        return self.gel_contact[1:]

    def failure(self) -> str | None:
        """The episode's failure reason after its last observation (tasks.outcome.failure_reason)."""
        return failure_reason(self.last_info, self.touching)


def _force(x) -> float:
    return 0.0 if x is None else float(x)
