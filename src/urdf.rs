//! URDF -> [`ArmModel`]: the serial chain of revolute joints that a URDF describes.
//!
//! `urdf-rs` parses the XML; this module picks the chain and turns it into the core's
//! model, the way Pinocchio's URDF reader does, so that the reference data compares one
//! to one:
//! - the root link (the one link that is no joint's child) is the fixed base; its inertia
//!   and that of every link welded to it are not part of the model;
//! - a `fixed` joint welds its child link into the body it hangs from (the inertias are
//!   added, the fixed joint's placement composes into the next joint's);
//! - `revolute` and `continuous` joints are the arm's joints, base first;
//! - anything else (prismatic, floating, planar, spherical, mimic joints, a branch with two
//!   moving joints, a loop) is refused with the joint's name: this model is a serial chain.

use crate::model::arm::{rotation_from_rpy, ArmJoint, ArmModel, RigidBodyInertia};
use nalgebra::{Matrix3, Vector3};

/// Limits a URDF gives for one joint (link side).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UrdfJointLimit {
    /// Position range, rad; infinite for a `continuous` joint.
    pub lower_rad: f64,
    pub upper_rad: f64,
    /// Largest torque, N*m (`effort`).
    pub effort_nm: f64,
    /// Largest speed, rad/s.
    pub velocity_rad_s: f64,
}

/// A URDF's arm: the model, and each joint's URDF name and limits (same order).
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfArm {
    /// The robot's `name` attribute.
    pub robot_name: String,
    pub model: ArmModel,
    pub joint_names: Vec<String>,
    pub limits: Vec<UrdfJointLimit>,
    /// The base link and the last link of the chain (the tool frame: the last link welded
    /// to the last moving body, e.g. an instrument tip).
    pub base_link: String,
    pub tip_link: String,
}

/// Why a URDF is not a serial arm this model can use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UrdfError {
    #[error("not a URDF: {0}")]
    Parse(String),
    #[error("joint {joint:?} names link {link:?}, which the file does not define")]
    UnknownLink { joint: String, link: String },
    #[error("the links must form one tree with one root; root links: {0:?}")]
    Roots(Vec<String>),
    #[error("link {link:?} is the child of more than one joint (a loop)")]
    Loop { link: String },
    #[error("joint {joint:?} is {kind}; only revolute, continuous and fixed joints are supported (a serial arm of revolute joints)")]
    JointKind { joint: String, kind: &'static str },
    #[error("joint {joint:?} mimics another joint; mimic joints are not supported")]
    Mimic { joint: String },
    #[error("the chain branches after link {link:?} into moving joints {joints:?}; an arm is one serial chain")]
    Branch { link: String, joints: Vec<String> },
    #[error("link {link:?}: {problem}")]
    Inertial { link: String, problem: String },
    #[error("{0}")]
    Model(String),
}

struct Pose {
    rotation: Matrix3<f64>,
    translation_m: Vector3<f64>,
}

impl Pose {
    fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation_m: Vector3::zeros(),
        }
    }
    fn from_urdf(p: &urdf_rs::Pose) -> Self {
        let [r, pi, y] = p.rpy.0;
        Self {
            rotation: rotation_from_rpy(r, pi, y),
            translation_m: Vector3::from(p.xyz.0),
        }
    }
    /// `self * other` (other's frame expressed through self's).
    fn then(&self, other: &Pose) -> Pose {
        Pose {
            rotation: self.rotation * other.rotation,
            translation_m: self.rotation * other.translation_m + self.translation_m,
        }
    }
}

fn link_inertia(link: &urdf_rs::Link) -> Result<RigidBodyInertia, UrdfError> {
    let i = &link.inertial;
    let t = &i.inertia;
    let local = RigidBodyInertia {
        mass_kg: i.mass.value,
        com_m: Vector3::zeros(),
        inertia_com_kg_m2: Matrix3::new(
            t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
        ),
    };
    local.validate().map_err(|e| UrdfError::Inertial {
        link: link.name.clone(),
        problem: e.to_string(),
    })?;
    let frame = Pose::from_urdf(&i.origin);
    Ok(local.transformed(&frame.rotation, &frame.translation_m))
}

fn kind_name(kind: &urdf_rs::JointType) -> &'static str {
    use urdf_rs::JointType::*;
    match kind {
        Revolute => "revolute",
        Continuous => "continuous",
        Prismatic => "prismatic",
        Fixed => "fixed",
        Floating => "floating",
        Planar => "planar",
        Spherical => "spherical",
    }
}

struct Walker<'a> {
    robot: &'a urdf_rs::Robot,
}

/// What hangs from one body: its welded inertia and the one moving joint beyond it.
struct Group<'a> {
    inertia: RigidBodyInertia,
    next: Option<(&'a urdf_rs::Joint, Pose)>,
    last_link: String,
    /// The last welded link's frame in the group's frame.
    last_pose: Pose,
}

impl<'a> Walker<'a> {
    fn link(&self, name: &str) -> &'a urdf_rs::Link {
        self.robot
            .links
            .iter()
            .find(|l| l.name == name)
            .expect("links checked before the walk")
    }

    /// The body that starts at `link`: every link welded to it, and its moving child joint.
    fn group(&self, link: &str) -> Result<Group<'a>, UrdfError> {
        let mut inertia = link_inertia(self.link(link))?;
        let mut moving: Vec<(&'a urdf_rs::Joint, Pose)> = Vec::new();
        let mut last_link = link.to_owned();
        let mut last_pose = Pose::identity();
        // Depth-first over fixed joints, each link's pose relative to the group's frame.
        let mut stack = vec![(link.to_owned(), Pose::identity())];
        while let Some((name, pose)) = stack.pop() {
            for joint in self.robot.joints.iter().filter(|j| j.parent.link == name) {
                if joint.mimic.is_some() {
                    return Err(UrdfError::Mimic {
                        joint: joint.name.clone(),
                    });
                }
                let at = pose.then(&Pose::from_urdf(&joint.origin));
                match joint.joint_type {
                    urdf_rs::JointType::Fixed => {
                        let child = link_inertia(self.link(&joint.child.link))?;
                        inertia =
                            inertia.welded(&child.transformed(&at.rotation, &at.translation_m));
                        last_link = joint.child.link.clone();
                        last_pose = Pose {
                            rotation: at.rotation,
                            translation_m: at.translation_m,
                        };
                        stack.push((joint.child.link.clone(), at));
                    }
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                        moving.push((joint, at));
                    }
                    ref other => {
                        return Err(UrdfError::JointKind {
                            joint: joint.name.clone(),
                            kind: kind_name(other),
                        })
                    }
                }
            }
        }
        if moving.len() > 1 {
            return Err(UrdfError::Branch {
                link: link.to_owned(),
                joints: moving.iter().map(|(j, _)| j.name.clone()).collect(),
            });
        }
        Ok(Group {
            inertia,
            next: moving.pop(),
            last_link,
            last_pose,
        })
    }
}

/// The arm in URDF text, with gravity `gravity_base_m_s2` in the root link's frame.
pub fn arm_from_urdf(text: &str, gravity_base_m_s2: Vector3<f64>) -> Result<UrdfArm, UrdfError> {
    let robot = urdf_rs::read_from_string(text).map_err(|e| UrdfError::Parse(e.to_string()))?;
    for joint in &robot.joints {
        for link in [&joint.parent.link, &joint.child.link] {
            if !robot.links.iter().any(|l| &l.name == link) {
                return Err(UrdfError::UnknownLink {
                    joint: joint.name.clone(),
                    link: link.clone(),
                });
            }
        }
    }
    for link in &robot.links {
        if robot
            .joints
            .iter()
            .filter(|j| j.child.link == link.name)
            .count()
            > 1
        {
            return Err(UrdfError::Loop {
                link: link.name.clone(),
            });
        }
    }
    let roots: Vec<String> = robot
        .links
        .iter()
        .filter(|l| !robot.joints.iter().any(|j| j.child.link == l.name))
        .map(|l| l.name.clone())
        .collect();
    let [root] = roots.as_slice() else {
        return Err(UrdfError::Roots(roots));
    };
    let walker = Walker { robot: &robot };
    let mut group = walker.group(root)?;
    let mut chain = Vec::new();
    let mut joint_names = Vec::new();
    let mut limits = Vec::new();
    let mut tip_link = group.last_link.clone();
    let mut tip_pose = Pose::identity();
    while let Some((joint, placement)) = group.next.take() {
        let next = walker.group(&joint.child.link)?;
        chain.push(ArmJoint {
            placement_rotation: placement.rotation,
            placement_translation_m: placement.translation_m,
            axis: Vector3::from(joint.axis.xyz.0),
            body: next.inertia,
        });
        joint_names.push(joint.name.clone());
        let continuous = joint.joint_type == urdf_rs::JointType::Continuous;
        limits.push(UrdfJointLimit {
            lower_rad: if continuous {
                f64::NEG_INFINITY
            } else {
                joint.limit.lower
            },
            upper_rad: if continuous {
                f64::INFINITY
            } else {
                joint.limit.upper
            },
            effort_nm: joint.limit.effort,
            velocity_rad_s: joint.limit.velocity,
        });
        tip_link = next.last_link.clone();
        tip_pose = Pose {
            rotation: next.last_pose.rotation,
            translation_m: next.last_pose.translation_m,
        };
        group = next;
    }
    let model = ArmModel::new(&chain, gravity_base_m_s2)
        .map(|m| m.with_tip(tip_pose.rotation, tip_pose.translation_m))
        .map_err(|e| {
            UrdfError::Model(match e {
                crate::model::arm::ArmModelError::Axis { joint }
                | crate::model::arm::ArmModelError::Placement { joint }
                | crate::model::arm::ArmModelError::Body { joint, .. } => {
                    format!("URDF joint {:?} (chain {e})", joint_names[joint])
                }
                other => other.to_string(),
            })
        })?;
    Ok(UrdfArm {
        robot_name: robot.name.clone(),
        model,
        joint_names,
        limits,
        base_link: root.clone(),
        tip_link,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: Vector3<f64> = Vector3::new(0.0, 0.0, -9.80665);

    fn link(name: &str) -> String {
        format!(
            r#"<link name="{name}"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>"#
        )
    }
    fn joint(name: &str, kind: &str, parent: &str, child: &str) -> String {
        format!(
            r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="5" velocity="2"/></joint>"#
        )
    }
    fn robot(parts: &[String]) -> String {
        format!(r#"<robot name="r">{}</robot>"#, parts.concat())
    }

    #[test]
    fn a_chain_with_fixed_links_becomes_the_revolute_joints_base_first() {
        let text = robot(&[
            link("base"),
            link("a"),
            link("b"),
            link("flange"),
            joint("j1", "revolute", "base", "a"),
            joint("j2", "continuous", "a", "b"),
            joint("weld", "fixed", "b", "flange"),
        ]);
        let arm = arm_from_urdf(&text, G).unwrap();
        assert_eq!(arm.joint_names, ["j1", "j2"]);
        assert_eq!(
            (arm.base_link.as_str(), arm.tip_link.as_str()),
            ("base", "flange")
        );
        // The base's 1 kg is dropped; the flange's is welded into b.
        assert_eq!(arm.model.moving_mass_kg(), 3.0);
        assert_eq!(arm.limits[0].upper_rad, 1.0);
        assert_eq!(arm.limits[1].upper_rad, f64::INFINITY);
        assert_eq!(arm.limits[1].effort_nm, 5.0);
    }

    #[test]
    fn what_is_not_a_serial_revolute_arm_is_refused_by_name() {
        let err = |parts: &[String]| arm_from_urdf(&robot(parts), G).unwrap_err().to_string();
        assert_eq!(
            err(&[link("base"), link("a"), joint("slide", "prismatic", "base", "a")]),
            "joint \"slide\" is prismatic; only revolute, continuous and fixed joints are supported (a serial arm of revolute joints)"
        );
        assert_eq!(
            err(&[
                link("base"),
                link("a"),
                link("b"),
                joint("left", "revolute", "base", "a"),
                joint("right", "revolute", "base", "b"),
            ]),
            "the chain branches after link \"base\" into moving joints [\"left\", \"right\"]; an arm is one serial chain"
        );
        assert_eq!(
            err(&[link("base"), link("other")]),
            "the links must form one tree with one root; root links: [\"base\", \"other\"]"
        );
        assert_eq!(
            err(&[link("base"), joint("j", "revolute", "base", "ghost")]),
            "joint \"j\" names link \"ghost\", which the file does not define"
        );
        let mimic =
            joint("j2", "revolute", "a", "b").replace("</joint>", r#"<mimic joint="j1"/></joint>"#);
        assert_eq!(
            err(&[
                link("base"),
                link("a"),
                link("b"),
                joint("j1", "revolute", "base", "a"),
                mimic
            ]),
            "joint \"j2\" mimics another joint; mimic joints are not supported"
        );
        let bad_inertia = link("a").replace(r#"ixx="0.01""#, r#"ixx="0.5""#);
        assert_eq!(
            err(&[link("base"), bad_inertia, joint("j", "revolute", "base", "a")]),
            "link \"a\": the inertia matrix must have non-negative principal moments that satisfy the triangle inequality (each <= the sum of the other two)"
        );
        assert!(arm_from_urdf("<robot", G)
            .unwrap_err()
            .to_string()
            .starts_with("not a URDF: "));
        let zero_axis = joint("j", "revolute", "base", "a").replace("0 1 0", "0 0 0");
        assert_eq!(
            err(&[link("base"), link("a"), zero_axis]),
            "URDF joint \"j\" (chain joint 0: the rotation axis is zero or not finite)"
        );
    }
}
