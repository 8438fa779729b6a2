use super::*;
use crate::schema::{OpSchema, ParamType};
use crate::se::{SeError, StructuringElement};
use crate::{param_choice, param_enum};

param_enum! {
    /// A test enum.
    pub enum Border {
        /// First.
        Reflect101 = "reflect101",
        /// Second.
        Constant = "constant",
    }
}

param_choice! {
    /// A test choice.
    pub enum Threshold {
        /// Share of the maximum.
        #[param(range(0.0, 1.0))]
        FractionOfMax(f64) = "fraction_of_max",
        /// The mean.
        Mean = "mean",
    }
}

crate::params! {
    /// Test parameters.
    #[derive(Debug, Clone, PartialEq)]
    pub struct Demo {
        /// Width of
        /// the kernel.
        #[param(above(0.0), at_most(10.0), unit("px"))]
        pub sigma: f64 = 1.0,
        /// Neighbours.
        #[param(one_of(&[4, 8]))]
        pub connectivity: u8 = 8,
        /// Window.
        #[param(odd, range(1, 99))]
        pub size: usize = 3,
        /// Border.
        pub border: Border = Border::Reflect101,
        /// Threshold.
        pub threshold: Threshold = Threshold::FractionOfMax(0.9),
        /// SE.
        pub se: StructuringElement = "square:3",
        /// Where.
        pub start: Point,
        /// Quad.
        #[param(len(4))]
        pub quad: Vec<f64> = vec![0.0, 0.0, 1.0, 1.0],
    }
    fn check(&self, ctx: &CheckContext<'_>) -> Result<(), ParamError> {
        if self.border == Border::Constant && !ctx.is_connected("image") {
            return Err(ParamError::invalid("border", "constant needs an image"));
        }
        Ok(())
    }
}

fn schema() -> OpSchema {
    let mut s = OpSchema::new("demo", "d").input(crate::PortSpec::image("image", &crate::PixelFormat::ALL));
    s.params = Demo::specs();
    s
}

fn decode_with(values: &[(&str, Value)]) -> Result<Demo, ParamError> {
    let values: Vec<(String, Value)> = values.iter().map(|(k, v)| (k.to_string(), v.clone())).collect();
    decode::<Demo>(&schema(), &values, &[true])
}

#[test]
fn the_declaration_is_the_schema() {
    let specs = Demo::specs();
    let names: Vec<&str> = specs.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "sigma",
            "connectivity",
            "size",
            "border",
            "threshold",
            "se",
            "start",
            "quad"
        ]
    );
    assert_eq!(specs[0].doc, "Width of the kernel.");
    assert_eq!(specs[0].unit, "px");
    assert_eq!(specs[0].default, Some(Value::Float(1.0)));
    assert_eq!(
        specs[0].ty.describe_constraint("sigma").unwrap(),
        "0.0 < sigma <= 10.0"
    );
    assert_eq!(
        specs[1].ty.describe_constraint("connectivity").unwrap(),
        "one of 4, 8"
    );
    assert_eq!(
        specs[2].ty.describe_constraint("size").unwrap(),
        "1 <= size <= 99, size odd"
    );
    assert_eq!(
        specs[3].ty,
        ParamType::Enum(vec!["reflect101".into(), "constant".into()])
    );
    assert_eq!(
        specs[4].default,
        Some(Value::Table(vec![("fraction_of_max".into(), Value::Float(0.9))]))
    );
    assert_eq!(specs[6].default, None, "no default: required");
}

#[test]
fn values_decode_into_the_struct() {
    let p = decode_with(&[
        ("start", Value::List(vec![3.into(), 4.into()])),
        ("sigma", Value::Int(2)),
        ("threshold", "mean".into()),
    ])
    .unwrap();
    assert_eq!(p.sigma, 2.0);
    assert_eq!(p.connectivity, 8);
    assert_eq!(p.border, Border::Reflect101);
    assert_eq!(p.threshold, Threshold::Mean);
    assert_eq!(p.se.width(), 3);
    assert_eq!(p.start, Point::new(3, 4));
}

#[test]
fn every_rule_of_the_declaration_is_checked() {
    let start = ("start", Value::List(vec![0.into(), 0.into()]));
    let refused = |v: (&str, Value)| decode_with(&[start.clone(), v]).unwrap_err();
    assert_eq!(
        refused(("connectivity", 6.into())).to_string(),
        "parameter `connectivity` cannot be 6"
    );
    assert_eq!(
        refused(("size", 4.into())).to_string(),
        "parameter `size` = 4 is out of range"
    );
    assert_eq!(
        refused(("sigma", 0.0.into())).to_string(),
        "parameter `sigma` = 0.0 is out of range"
    );
    assert_eq!(
        refused(("sigma", "wide".into())).to_string(),
        "parameter `sigma` must be a number, found a string"
    );
    assert_eq!(
        refused(("border", "wrap".into())).to_string(),
        "parameter `border` cannot be \"wrap\""
    );
    let e = refused((
        "threshold",
        Value::Table(vec![("fraction_of_max".into(), 2.0.into())]),
    ));
    assert_eq!(e.location, Location::Entry);
    assert_eq!(e.to_string(), "`fraction_of_max` = 2 is out of range");
    assert!(matches!(
        refused(("se", "square:4".into())).violation,
        Violation::StructuringElement(SeError::EvenSide { got: 4, .. })
    ));
    assert_eq!(
        refused(("quad", Value::List(vec![1.into()]))).to_string(),
        "parameter `quad` takes 4 values, found 1"
    );
    assert_eq!(
        decode_with(&[]).unwrap_err().violation,
        Violation::Missing,
        "a required parameter"
    );
    assert_eq!(
        refused(("connectivity", 300.into())).violation,
        Violation::NotAllowed { value: "300".into() }
    );
}

#[test]
fn rules_between_parameters_see_the_connected_inputs() {
    let values = vec![
        ("start".to_string(), Value::List(vec![0.into(), 0.into()])),
        ("border".to_string(), "constant".into()),
    ];
    assert!(decode::<Demo>(&schema(), &values, &[true]).is_ok());
    let e = decode::<Demo>(&schema(), &values, &[false]).unwrap_err();
    assert_eq!(e.to_string(), "constant needs an image");
    assert_eq!(e.param, "border");
}

/// Small enough to return by value everywhere (clippy's
/// `result_large_err` draws the line at 128 bytes).
#[test]
fn param_errors_are_small() {
    assert!(
        std::mem::size_of::<ParamError>() <= 128,
        "{}",
        std::mem::size_of::<ParamError>()
    );
}

#[test]
fn integer_types_bound_their_fields() {
    let spec = Field::<u8>::new("step").at_least(1).into_spec();
    assert_eq!(spec.ty.describe_constraint("step").unwrap(), "1 <= step <= 255");
    assert!(check_value(&spec, &Value::Int(256)).is_err());
    let spec = Field::<i64>::new("n").into_spec();
    assert_eq!(spec.ty.describe_constraint("n"), None);
    let spec = Field::<u64>::new("n").into_spec();
    assert_eq!(spec.ty.describe_constraint("n").unwrap(), "n >= 0");
}

#[test]
#[should_panic(expected = "the default of parameter `step` is invalid")]
fn a_default_that_breaks_its_own_rule_is_a_bug() {
    let _ = Field::<u8>::new("step").range(1, 255).default(0u8).into_spec();
}

#[test]
fn enum_names_written_as_toml_literals_are_read_as_names() {
    param_enum! {
        /// Which pixels.
        pub enum Targets {
            /// Non-zero.
            True = "true",
            /// Zero.
            False = "false",
        }
    }
    let spec = Field::<Targets>::new("to").into_spec();
    assert_eq!(Targets::decode(&spec, &Value::Bool(false)), Ok(Targets::False));
    assert!(Targets::decode(&spec, &Value::Int(3)).is_err());
}
