"""Joint plants for the tests, built in code (the presets have their own tests): every friction law, ideal and twin."""

from mckibben.models.friction import friction_names, from_ratios
from mckibben.models.joint import AntagonisticJoint
from mckibben.models.joint_plant import JointPlant
from mckibben.models.mckibben import BAR, TonduLopezMuscle
from mckibben.models.pneumatics import PneumaticChain

LAW_RATIOS = {"viscous": {"viscous_ratio": 0.02}, "textile": {"fs_ratio": 0.01, "fk_ratio": 0.02, "vk": 0.01},
              "coulomb": {"fs_ratio": 0.01}, "lugre": {"fs_ratio": 0.01, "fk_ratio": 0.02, "vk": 0.01}, "none": {}}


def laas_joint(**kw) -> AntagonisticJoint:
    """The LAAS elbow's geometry (gkharish/pneumaticarm7R numbers), a 0.5 kg link at 0.12 m."""
    m = TonduLopezMuscle(0.185, 0.0085, 20.0, 1.25)
    args = dict(link_mass=0.5, link_com=0.12, viscous=0.05)
    args.update(kw)
    return AntagonisticJoint(m, 0.015, 0.15, 0.0036, **args)


def joint_plant(friction: str | None = "textile", *, twin: bool = False, p0_bar: float = 2.0, **kw) -> JointPlant:
    """A joint plant with one registered friction law per muscle (None: no sleeve friction)."""
    joint = kw.pop("joint", None) or laas_joint()
    base = JointPlant(joint, p0=p0_bar * BAR, pneumatics=PneumaticChain() if twin else None, **kw)
    if friction is None:
        return base
    law = from_ratios(friction, base.f_ref, **LAW_RATIOS.get(friction, {}))
    return JointPlant(joint, p0=p0_bar * BAR, friction=law, pneumatics=base.pneumatics, **kw)


def every_joint_plant():
    """(id, plant) for every friction law on the ideal joint, and the twin with the textile law."""
    out = [(f"joint-{law}", joint_plant(law)) for law in friction_names()]
    out.append(("joint-nofriction", joint_plant(None)))
    out.append(("joint-twin-textile", joint_plant("textile", twin=True)))
    return out
