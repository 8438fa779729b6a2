//! The registry of diagnostic codes.
//!
//! Every problem the host reports while reading a pipeline carries one of
//! these codes (`mmpipe::out_of_range`): stable names that scripts and
//! tests can match, that `mmpipe explain CODE` describes (like
//! `rustc --explain`), and that `docs/diagnostics.md` lists (generated from
//! this table by `mmpipe docs --diagnostics`, with a test that it is up to
//! date). A code is added here, once, and used by name; a typo is a compile
//! error rather than a new, undocumented code.

macro_rules! codes {
    ($(
        $variant:ident = $name:literal {
            $summary:literal,
            $what_to_do:literal
        }
    )*) => {
        /// A diagnostic code.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        #[non_exhaustive]
        pub enum Code {
            $(
                #[doc = $summary]
                $variant,
            )*
        }

        impl Code {
            /// Every code, in the order of the registry.
            pub const ALL: &'static [Code] = &[$(Code::$variant),*];

            /// The code as printed (`mmpipe::out_of_range`).
            pub fn as_str(self) -> &'static str {
                match self {
                    $(Code::$variant => concat!("mmpipe::", $name),)*
                }
            }

            /// What the code means, in one line.
            pub fn summary(self) -> &'static str {
                match self {
                    $(Code::$variant => $summary,)*
                }
            }

            /// How a problem with this code is usually resolved.
            pub fn what_to_do(self) -> &'static str {
                match self {
                    $(Code::$variant => $what_to_do,)*
                }
            }
        }
    };
}

codes! {
    NotText = "not_text" {
        "The pipeline file is not UTF-8 text.",
        "Pipelines are TOML files; save the file as UTF-8."
    }
    ReadFailed = "read_failed" {
        "The pipeline file could not be read.",
        "Check the path and the file's permissions."
    }
    TomlSyntax = "toml_syntax" {
        "The file is not valid TOML.",
        "Fix the syntax at the position shown; nothing else is checked until the file parses."
    }
    TooDeep = "too_deep" {
        "A value is nested deeper than the reader accepts.",
        "Flatten the value: parameters are scalars, short lists or one-entry tables."
    }
    BadNumber = "bad_number" {
        "A number cannot be represented (an integer beyond 64 bits, say).",
        "Write a smaller number, or a float."
    }
    UnknownKey = "unknown_key" {
        "A key that the pipeline language does not know, in [pipeline], a node or [sweep].",
        "Check the spelling against docs/pipeline-language.md; node parameters are checked against the operator instead."
    }
    WrongType = "wrong_type" {
        "A value of the wrong type: a string where a number belongs, a float for an integer, ...",
        "Write a value of the type the message names (`mmpipe inspect OP` shows every parameter's type)."
    }
    NoNodes = "no_nodes" {
        "The pipeline declares no nodes.",
        "Add at least one [nodes.NAME] table with an `op`."
    }
    MissingOp = "missing_op" {
        "A node without an `op`.",
        "Add op = \"...\" naming the operator the node runs (`mmpipe plugins` lists them)."
    }
    UnknownOp = "unknown_op" {
        "No loaded plugin provides the operator.",
        "Check the name (`mmpipe plugins`), or load the plugin that provides it with --plugin-dir or MMPIPE_PLUGIN_PATH."
    }
    UnknownPlugin = "unknown_plugin" {
        "A node pins a plugin that does not provide its operator.",
        "Pin one of the plugins the message lists, or remove `plugin = ...`."
    }
    AmbiguousOp = "ambiguous_op" {
        "Two loaded plugins provide the operator.",
        "Pin one in the node with plugin = \"NAME\"."
    }
    UnknownParam = "unknown_param" {
        "The operator has no parameter of that name.",
        "Check the spelling (`mmpipe inspect OP` lists the parameters)."
    }
    MissingParam = "missing_param" {
        "A required parameter (one without a default) is not set.",
        "Set it in the node, or with --set node.param=value."
    }
    OutOfRange = "out_of_range" {
        "A number outside the parameter's declared range, or not among its allowed values.",
        "Choose a value the message's `allowed:` line admits."
    }
    NotFinite = "not_finite" {
        "A float parameter set to NaN or an infinity.",
        "Write a finite number."
    }
    BadEnum = "bad_enum" {
        "A string parameter set to a name it does not take.",
        "Use one of the names listed (the help suggests the nearest)."
    }
    BadChoice = "bad_choice" {
        "A choice parameter (\"mean\" or { fraction_of_max = 0.9 }) written with an unknown or malformed variant.",
        "Write a variant name, or a one-entry table for a variant that carries a value."
    }
    BadSe = "bad_se" {
        "An invalid structuring element.",
        "Write square:n, rect:WxH, cross:n (odd sizes), disk:r, or a 0/1 matrix with odd sides."
    }
    EmptyList = "empty_list" {
        "A list parameter given an empty list.",
        "Give at least one value."
    }
    WrongLength = "wrong_length" {
        "A list parameter with the wrong number of values.",
        "Give exactly the number of values the message states."
    }
    InvalidParam = "invalid_param" {
        "The operator refuses the parameters: a rule between parameters, or between a parameter and the connected inputs.",
        "Read the operator's message; `mmpipe inspect OP` documents its parameters and ports."
    }
    CheckPanicked = "check_panicked" {
        "The operator's parameter check panicked: a bug in the plugin.",
        "Report it to the plugin's authors, with the pipeline."
    }
    InputMissing = "input_missing" {
        "An input file that does not exist.",
        "Check the path: paths in a pipeline are relative to its folder, paths on the command line to the current folder."
    }
    OutputIsDir = "output_is_dir" {
        "An output path that names a folder.",
        "Name a file inside the folder."
    }
    OutputDirMissing = "output_dir_missing" {
        "An output file in a folder that does not exist, outside the pipeline's output folder.",
        "Create the folder first, or write below the pipeline's output_dir (created before the run)."
    }
    UnknownNode = "unknown_node" {
        "A reference (an input, --set, the sweep) names a node the pipeline does not have.",
        "Check the node id (the help suggests the nearest)."
    }
    UnknownPort = "unknown_port" {
        "A reference names a port the operator does not have.",
        "Use one of the ports the help lists (`mmpipe inspect OP`)."
    }
    AmbiguousPort = "ambiguous_port" {
        "A reference to a node with several outputs does not say which.",
        "Write \"node.port\"."
    }
    DuplicateInput = "duplicate_input" {
        "An input port connected twice.",
        "Connect each input port once."
    }
    UnconnectedInput = "unconnected_input" {
        "A required input port is not connected.",
        "Connect it with inputs = { port = \"node.port\" }."
    }
    TypeMismatch = "type_mismatch" {
        "An edge joins an output and an input of different kinds or pixel formats.",
        "Convert between them (e.g. gaussian's `output` parameter), or connect a matching output."
    }
    Cycle = "cycle" {
        "The nodes' inputs form a cycle.",
        "Break the chain the message prints: a pipeline is a directed acyclic graph."
    }
    BadSet = "bad_set" {
        "A --set override that is not node.param=value, or that changes a sweep the pipeline lacks.",
        "Write --set node.param=value (or sweep.key=value for a pipeline with a [sweep])."
    }
    BadInput = "bad_input" {
        "An --input that is not NAME=FILE.",
        "Write --input NAME=FILE, NAME being one of the pipeline's declared inputs."
    }
    UnknownInput = "unknown_input" {
        "An --input names an input the pipeline does not declare.",
        "Use a name from [pipeline] inputs, or declare it there."
    }
    SweepParam = "sweep_param" {
        "The sweep's `param` is missing or does not name node.param (or node.param.variant).",
        "Write param = \"node.param\"."
    }
    SweepValues = "sweep_values" {
        "The sweep's values are missing, empty, or given both as `values` and as `range`.",
        "Give values = [...] or range = { start = ..., stop = ..., step = ... }."
    }
    SweepMetric = "sweep_metric" {
        "The sweep's `metric` is missing, not a scalar output, or does not depend on the swept node.",
        "Name a scalar output downstream of the swept parameter, as metric = \"node.port\"."
    }
    SweepGoal = "sweep_goal" {
        "The sweep's `goal` is neither \"minimize\" nor \"maximize\".",
        "Write goal = \"minimize\" or goal = \"maximize\"."
    }
    SweepTable = "sweep_table" {
        "The sweep's `table` is not a plain file name stem.",
        "Write a name without folders (the table is written to the output folder)."
    }
    SweepKeep = "sweep_keep" {
        "The sweep's `keep` is neither \"best\" nor \"all\", or \"all\" would write every trial to the same files.",
        "Write keep = \"best\", or keep = \"all\" with output paths that differ per trial."
    }
    SweepColumns = "sweep_columns" {
        "The sweep's `columns` are not \"node.port\" or \"node.port.field\" strings naming scalar, table or path outputs.",
        "List outputs as \"node.port\" (scalars) or \"node.port.field\" (fields of tables and paths)."
    }
}

impl Code {
    /// The code named `text`, with or without the `mmpipe::` prefix.
    pub fn parse(text: &str) -> Option<Code> {
        let name = text.strip_prefix("mmpipe::").unwrap_or(text);
        Code::ALL
            .iter()
            .copied()
            .find(|c| &c.as_str()["mmpipe::".len()..] == name)
    }

    /// What `mmpipe explain CODE` prints.
    pub fn explanation(self) -> String {
        format!(
            "{}\n\n{}\n\nWhat to do: {}\n",
            self.as_str(),
            self.summary(),
            self.what_to_do()
        )
    }
}

impl std::fmt::Display for Code {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// `docs/diagnostics.md`: every code with its meaning.
pub fn reference() -> String {
    let mut out = String::from(
        "# Diagnostic codes\n\n\
         Every problem mmpipe reports while reading a pipeline carries one of these codes.\n\
         `mmpipe explain CODE` prints the entry of one. This page is generated by\n\
         `mmpipe docs --diagnostics` from the host's registry (`framework/host/src/codes.rs`);\n\
         a test keeps it up to date.\n\n\
         | code | meaning | what to do |\n|---|---|---|\n",
    );
    for code in Code::ALL {
        out.push_str(&format!(
            "| `{}` | {} | {} |\n",
            code.as_str(),
            code.summary().replace('|', "\\|"),
            code.what_to_do().replace('|', "\\|")
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_unique_and_parse_back() {
        let mut names: Vec<&str> = Code::ALL.iter().map(|c| c.as_str()).collect();
        let n = names.len();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), n, "a code listed twice");
        for &code in Code::ALL {
            assert_eq!(Code::parse(code.as_str()), Some(code));
            assert_eq!(Code::parse(&code.as_str()[8..]), Some(code));
            assert!(code.summary().ends_with('.') && code.what_to_do().ends_with('.'));
        }
        assert_eq!(Code::parse("mmpipe::nonsense"), None);
    }
}
