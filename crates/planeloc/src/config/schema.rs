//! The schema machinery every section is declared with: [`FieldSpec`] and [`SectionSpec`] (what
//! the TOML key, type and range checks and the configuration reference are generated from),
//! [`TomlType`], [`Range`], and the macros `section!` (one leaf section: struct, `Default`,
//! field table) and `config_enum!` (an enum written in TOML as a lower-case string).
//!
//! The macros are exported to the sibling files by `#[macro_use]` on this module, which
//! `config/mod.rs` declares before every section file. Their expansions name the types here by
//! their full `$crate::config::` paths, so a section file needs no imports.

use std::fmt;

/// One field of a leaf section, as declared in its `section!` block: what the configuration
/// reference, the TOML key check and the range validation are generated from.
#[derive(Debug, Clone, Copy)]
pub struct FieldSpec {
    /// Field name, i.e. the last component of its dotted TOML key.
    pub name: &'static str,
    /// The value's type as written in TOML (see [`TomlType`]).
    pub toml_type: &'static str,
    /// The field's doc comment (meaning, paper symbol and section), one line per doc line.
    pub doc: &'static str,
    /// Allowed values (checked for every number, element-wise for arrays).
    pub range: Range,
    /// Checks that a TOML value has the field's type; the error says what was expected.
    pub(super) check_type: fn(&toml::Value) -> Result<(), String>,
}

/// How values of a field type are written in TOML, as shown in the configuration reference.
pub trait TomlType {
    /// Short description, e.g. `float` or `one of: "hull" "centroid"`.
    const TOML_TYPE: &'static str;
}

impl TomlType for f64 {
    const TOML_TYPE: &'static str = "float";
}

impl TomlType for usize {
    const TOML_TYPE: &'static str = "integer >= 0";
}

impl TomlType for i32 {
    const TOML_TYPE: &'static str = "integer";
}

impl TomlType for bool {
    const TOML_TYPE: &'static str = "boolean";
}

impl TomlType for [f64; 6] {
    const TOML_TYPE: &'static str = "array of 6 floats";
}

impl TomlType for Option<String> {
    const TOML_TYPE: &'static str = "string, or absent";
}

impl TomlType for Option<usize> {
    const TOML_TYPE: &'static str = "integer >= 0, or absent";
}

/// Allowed values of a numeric field (integers are compared as `f64`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    /// Any value of the field's type.
    Any,
    /// Strictly greater than the bound.
    Gt(f64),
    /// Greater than or equal to the bound.
    Ge(f64),
    /// Within the closed interval.
    Within(f64, f64),
}

impl Range {
    /// Whether `value` is allowed (NaN never is, except under [`Range::Any`]).
    pub fn contains(&self, value: f64) -> bool {
        match *self {
            Self::Any => true,
            Self::Gt(bound) => value > bound,
            Self::Ge(bound) => value >= bound,
            Self::Within(low, high) => (low..=high).contains(&value),
        }
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Any => write!(f, "any value"),
            Self::Gt(bound) => write!(f, "> {bound}"),
            Self::Ge(bound) => write!(f, ">= {bound}"),
            Self::Within(low, high) => write!(f, "in [{low}, {high}]"),
        }
    }
}

/// A leaf section of [`Config`](super::Config): its dotted TOML path, doc and fields.
#[derive(Debug, Clone, Copy)]
pub struct SectionSpec {
    /// Dotted TOML path of the section, e.g. `localize.solver`.
    pub path: &'static str,
    /// The section's doc comment.
    pub doc: &'static str,
    /// The section's fields.
    pub fields: &'static [FieldSpec],
}

/// Translates the range syntax of `section!` (`[> 0.0]`, `[>= 1.0]`, `[0.0 ..= 1.0]`, `[any]`).
macro_rules! range {
    (any) => {
        $crate::config::Range::Any
    };
    (> $bound:literal) => {
        $crate::config::Range::Gt($bound)
    };
    (>= $bound:literal) => {
        $crate::config::Range::Ge($bound)
    };
    ($low:literal ..= $high:literal) => {
        $crate::config::Range::Within($low, $high)
    };
}

/// Declares one leaf section: the struct (with generated default/range docs), its `Default`
/// and its [`FieldSpec`] table. See the `config` module doc.
macro_rules! section {
    (
        $(#[doc = $sdoc:literal])*
        $name:ident {
            $(
                $(#[doc = $doc:literal])*
                $field:ident : $ty:ty = $default:expr, [$($range:tt)*];
            )*
        }
    ) => {
        $(#[doc = $sdoc])*
        #[derive(Debug, Clone, PartialEq, ::serde::Serialize, ::serde::Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            $(
                $(#[doc = $doc])*
                #[doc = ""]
                #[doc = concat!(
                    "Default (PlaneLoc): `", stringify!($default),
                    "`. Allowed: `", stringify!($($range)*), "`."
                )]
                pub $field: $ty,
            )*
        }

        impl Default for $name {
            fn default() -> Self {
                Self { $($field: $default,)* }
            }
        }

        impl $name {
            /// The section's doc comment.
            pub const DOC: &'static str = concat!($($sdoc, "\n",)*);
            /// The section's fields in declaration order.
            pub const FIELDS: &'static [$crate::config::FieldSpec] = &[
                $(
                    $crate::config::FieldSpec {
                        name: stringify!($field),
                        toml_type: <$ty as $crate::config::TomlType>::TOML_TYPE,
                        doc: concat!($($doc, "\n",)*),
                        range: range!($($range)*),
                        check_type: |value| {
                            value.clone().try_into::<$ty>().map(|_| ()).map_err(|e| e.to_string())
                        },
                    },
                )*
            ];

            /// The section's spec when it sits at the dotted TOML `path`.
            pub const fn spec(path: &'static str) -> $crate::config::SectionSpec {
                $crate::config::SectionSpec { path, doc: Self::DOC, fields: Self::FIELDS }
            }
        }
    };
}

/// Declares a configuration enum written in TOML as a lower-case string.
macro_rules! config_enum {
    (
        $(#[doc = $doc:literal])*
        $name:ident { $( $(#[doc = $vdoc:literal])* $variant:ident = $text:literal, )* }
    ) => {
        $(#[doc = $doc])*
        #[doc = ""]
        #[doc = concat!("In TOML one of:", $(" `\"", $text, "\"`",)* ".")]
        #[derive(
            Debug, Clone, Copy, PartialEq, Eq, Hash, ::serde::Serialize, ::serde::Deserialize,
        )]
        pub enum $name {
            $(
                $(#[doc = $vdoc])*
                #[serde(rename = $text)]
                $variant,
            )*
        }

        impl $crate::config::TomlType for $name {
            const TOML_TYPE: &'static str = concat!("one of:", $(" \"", $text, "\"",)*);
        }
    };
}
