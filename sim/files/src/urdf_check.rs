//! The numbers of a URDF file checked by name before urdf-rs reads it.
//!
//! urdf-rs refuses a bad number without saying where it is ("invalid float
//! literal", "Wrong vector element count, expected 3 found 2 for [0.3abc 0
//! 0]" for three words one of which is no number). This pass walks the
//! elements the loader uses and names the link or joint, the element and
//! the attribute of the first fault:
//!
//! * a vector attribute (`xyz`, `rpy`) holds exactly three words, each an
//!   `f64` as Rust reads it (`nan` and `inf` pass here; the loader's
//!   finiteness checks name them later);
//! * a scalar attribute holds one such word;
//! * the attributes urdf-rs requires are present (`<mass value>`, the six
//!   of `<inertia>`, a joint's `name` and `type`, `<parent link>`,
//!   `<child link>`, a link's `name`), and `<inertial>` holds `<mass>` and
//!   `<inertia>`;
//! * no element the loader reads comes twice in one joint or link.
//!
//! `<visual>` and `<collision>` (geometry, meshes, colours) and the robot's
//! top-level `<material>`s play no part in the dynamics: [`strip_geometry`]
//! removes them before urdf-rs reads the file, so a fault there (a box
//! `size` of two numbers, a shape urdf-rs does not know) does not refuse an
//! arm whose masses are good.

use std::fmt;

/// Which words an attribute holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// Exactly three numbers.
    Vector3,
    /// One number.
    Scalar,
}

impl Kind {
    fn expected(self) -> &'static str {
        match self {
            Kind::Vector3 => "three numbers separated by spaces",
            Kind::Scalar => "a number",
        }
    }
    fn accepts(self, text: &str) -> bool {
        let mut n = 0usize;
        for w in text.split_whitespace() {
            if w.parse::<f64>().is_err() {
                return false;
            }
            n += 1;
        }
        n == match self {
            Kind::Vector3 => 3,
            Kind::Scalar => 1,
        }
    }
}

/// One child element of a joint or of `<inertial>` and its numeric
/// attributes: name, kind, required.
struct Spec {
    element: &'static str,
    attributes: &'static [(&'static str, Kind, bool)],
}

const ORIGIN: Spec = Spec {
    element: "origin",
    attributes: &[("xyz", Kind::Vector3, false), ("rpy", Kind::Vector3, false)],
};

/// What urdf-rs reads of a joint (`<limit effort velocity>` have their own
/// check, with the joint named, in the loader).
const JOINT_PARTS: [Spec; 7] = [
    ORIGIN,
    Spec {
        element: "axis",
        attributes: &[("xyz", Kind::Vector3, false)],
    },
    Spec {
        element: "limit",
        attributes: &[
            ("lower", Kind::Scalar, false),
            ("upper", Kind::Scalar, false),
        ],
    },
    Spec {
        element: "dynamics",
        attributes: &[
            ("damping", Kind::Scalar, false),
            ("friction", Kind::Scalar, false),
        ],
    },
    Spec {
        element: "calibration",
        attributes: &[
            ("rising", Kind::Scalar, false),
            ("falling", Kind::Scalar, false),
        ],
    },
    Spec {
        element: "mimic",
        attributes: &[
            ("multiplier", Kind::Scalar, false),
            ("offset", Kind::Scalar, false),
        ],
    },
    Spec {
        element: "safety_controller",
        attributes: &[
            ("soft_lower_limit", Kind::Scalar, false),
            ("soft_upper_limit", Kind::Scalar, false),
            ("k_position", Kind::Scalar, false),
            ("k_velocity", Kind::Scalar, false),
        ],
    },
];

/// What urdf-rs reads of a link's `<inertial>`.
const INERTIAL_PARTS: [Spec; 3] = [
    ORIGIN,
    Spec {
        element: "mass",
        attributes: &[("value", Kind::Scalar, true)],
    },
    Spec {
        element: "inertia",
        attributes: &[
            ("ixx", Kind::Scalar, true),
            ("ixy", Kind::Scalar, true),
            ("ixz", Kind::Scalar, true),
            ("iyy", Kind::Scalar, true),
            ("iyz", Kind::Scalar, true),
            ("izz", Kind::Scalar, true),
        ],
    },
];

/// The first fault of the pass; its text names the owner, the element and
/// the attribute.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum AttrFault {
    /// An attribute whose text is not what its kind needs.
    BadNumber {
        /// `joint 'j1' <origin>`, `link 'l2' <inertia>`.
        element: String,
        /// The attribute.
        attribute: &'static str,
        /// Its text (at most 40 characters).
        text: String,
        /// What it must hold.
        expected: &'static str,
    },
    /// A required attribute or element is absent.
    Missing {
        /// The owner: `joint 'j1'`, `link 'l2' <inertia>`, `the 3rd <joint>`.
        element: String,
        /// What is missing: `attribute ixy`, `<parent link="...">`.
        part: String,
    },
    /// An element the loader reads appears twice in one owner.
    Twice {
        /// The owner.
        element: String,
        /// The repeated child.
        child: &'static str,
    },
}

impl fmt::Display for AttrFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AttrFault::BadNumber {
                element,
                attribute,
                text,
                expected,
            } => write!(f, "{element} {attribute}=\"{text}\": expected {expected}"),
            AttrFault::Missing { element, part } => write!(f, "{element}: {part} is missing"),
            AttrFault::Twice { element, child } => {
                write!(f, "{element} has more than one <{child}>")
            }
        }
    }
}

/// `1st`, `2nd`, `3rd`, `4th`, ... `11th`, `12th`, `13th`, `21st`.
fn ordinal(n: usize) -> String {
    let suffix = match (n % 10, n % 100) {
        (_, 11..=13) => "th",
        (1, _) => "st",
        (2, _) => "nd",
        (3, _) => "rd",
        _ => "th",
    };
    format!("{n}{suffix}")
}

/// The child elements of `e` named `name`.
fn children<'a>(e: &'a xml::Element, name: &'a str) -> impl Iterator<Item = &'a xml::Element> {
    e.children.iter().filter_map(move |c| match c {
        xml::Xml::ElementNode(c) if c.name == name => Some(c),
        _ => None,
    })
}

/// The one child `name` of `e` (`None` when absent), or a fault when it
/// comes twice.
fn single<'a>(
    e: &'a xml::Element,
    name: &'static str,
    owner: &dyn Fn() -> String,
) -> Result<Option<&'a xml::Element>, AttrFault> {
    let mut it = children(e, name);
    let first = it.next();
    if it.next().is_some() {
        return Err(AttrFault::Twice {
            element: owner(),
            child: name,
        });
    }
    Ok(first)
}

/// Checks the attributes of `spec` on `e` (owned by `owner`).
fn check_spec(e: &xml::Element, spec: &Spec, owner: &str) -> Result<(), AttrFault> {
    let element = || format!("{owner} <{}>", spec.element);
    for &(attr, kind, required) in spec.attributes {
        match e.get_attribute(attr, None) {
            None if required => {
                return Err(AttrFault::Missing {
                    element: element(),
                    part: format!("attribute {attr}"),
                })
            }
            None => {}
            Some(text) if !kind.accepts(text) => {
                return Err(AttrFault::BadNumber {
                    element: element(),
                    attribute: attr,
                    text: text.chars().take(40).collect(),
                    expected: kind.expected(),
                })
            }
            Some(_) => {}
        }
    }
    Ok(())
}

/// Checks each part of `specs` that `e` holds (at most one of each).
fn check_parts(e: &xml::Element, specs: &[Spec], owner: &str) -> Result<(), AttrFault> {
    for spec in specs {
        if let Some(part) = single(e, spec.element, &|| owner.to_owned())? {
            check_spec(part, spec, owner)?;
        }
    }
    Ok(())
}

/// `<parent link>` or `<child link>` of a joint: present once, with `link`.
fn check_link_ref(j: &xml::Element, which: &'static str, owner: &str) -> Result<(), AttrFault> {
    let missing = || AttrFault::Missing {
        element: owner.to_owned(),
        part: format!("<{which} link=\"...\">"),
    };
    let e = single(j, which, &|| owner.to_owned())?.ok_or_else(missing)?;
    e.get_attribute("link", None)
        .map(|_| ())
        .ok_or_else(missing)
}

fn check_joint(j: &xml::Element, index: usize) -> Result<(), AttrFault> {
    let Some(name) = j.get_attribute("name", None) else {
        return Err(AttrFault::Missing {
            element: format!("the {} <joint>", ordinal(index + 1)),
            part: "attribute name".to_owned(),
        });
    };
    let owner = format!("joint '{name}'");
    if j.get_attribute("type", None).is_none() {
        return Err(AttrFault::Missing {
            element: owner,
            part: "attribute type".to_owned(),
        });
    }
    check_link_ref(j, "parent", &owner)?;
    check_link_ref(j, "child", &owner)?;
    check_parts(j, &JOINT_PARTS, &owner)
}

fn check_link(l: &xml::Element, index: usize) -> Result<(), AttrFault> {
    let Some(name) = l.get_attribute("name", None) else {
        return Err(AttrFault::Missing {
            element: format!("the {} <link>", ordinal(index + 1)),
            part: "attribute name".to_owned(),
        });
    };
    let owner = format!("link '{name}'");
    let Some(inertial) = single(l, "inertial", &|| owner.clone())? else {
        return Ok(());
    };
    for part in ["mass", "inertia"] {
        if children(inertial, part).next().is_none() {
            return Err(AttrFault::Missing {
                element: format!("{owner} <inertial>"),
                part: format!("<{part}>"),
            });
        }
    }
    check_parts(inertial, &INERTIAL_PARTS, &owner)
}

/// The first attribute fault of the joints and links of `root` (file
/// order: joints, then links).
///
/// # Errors
/// [`AttrFault`].
pub fn check_attributes(root: &xml::Element) -> Result<(), AttrFault> {
    for (i, j) in children(root, "joint").enumerate() {
        check_joint(j, i)?;
    }
    for (i, l) in children(root, "link").enumerate() {
        check_link(l, i)?;
    }
    Ok(())
}

/// Removes every link's `<visual>` and `<collision>` and the robot's
/// `<material>`s; true when anything was removed.
pub fn strip_geometry(root: &mut xml::Element) -> bool {
    let geometry = |c: &xml::Xml, names: &[&str]| matches!(c, xml::Xml::ElementNode(e) if names.contains(&e.name.as_str()));
    let before = root.children.len();
    root.children.retain(|c| !geometry(c, &["material"]));
    let mut removed = root.children.len() != before;
    for c in &mut root.children {
        let xml::Xml::ElementNode(l) = c else {
            continue;
        };
        if l.name != "link" {
            continue;
        }
        let n = l.children.len();
        l.children
            .retain(|c| !geometry(c, &["visual", "collision"]));
        removed |= l.children.len() != n;
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_count_words_and_parse_each() {
        assert!(Kind::Vector3.accepts(" 1 -2.5e3\t0 "));
        assert!(Kind::Vector3.accepts("nan inf 0"));
        assert!(!Kind::Vector3.accepts("0.3abc 0 0"));
        assert!(!Kind::Vector3.accepts("1 2"));
        assert!(!Kind::Vector3.accepts("1 2 3 4"));
        assert!(!Kind::Vector3.accepts(""));
        assert!(Kind::Scalar.accepts(" 5 "));
        assert!(!Kind::Scalar.accepts("five"));
        assert!(!Kind::Scalar.accepts("1 2"));
    }

    #[test]
    fn ordinals() {
        let got: Vec<String> = [1, 2, 3, 4, 11, 12, 13, 21, 22, 101, 111]
            .iter()
            .map(|&n| ordinal(n))
            .collect();
        assert_eq!(
            got,
            [
                "1st", "2nd", "3rd", "4th", "11th", "12th", "13th", "21st", "22nd", "101st",
                "111th"
            ]
        );
    }
}
