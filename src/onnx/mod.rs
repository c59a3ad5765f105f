//! ONNX graphs: the protos of `proto/onnx.proto` (prost) and a [`Graph`] builder that names
//! values, stores weights as initializers and encodes a [`proto::ModelProto`].
//!
//! Written here rather than taken from a crate: the Rust ONNX crates read graphs (tract,
//! burn-import's onnx-ir) or wrap a runtime (ort); none builds one. The builder is Burn-free:
//! what the network's layers emit into it is in `model::onnx`.

use std::collections::BTreeMap;

use prost::Message;

/// The protos of `proto/onnx.proto`, as prost generates them.
#[allow(clippy::all, missing_docs)]
pub mod proto {
    include!(concat!(env!("OUT_DIR"), "/onnx.rs"));
}

use proto::attribute_proto::AttributeType;
use proto::tensor_proto::DataType;
use proto::tensor_shape_proto::{Dimension, dimension};
use proto::type_proto::{Tensor as TensorType, Value as TypeValue};
use proto::{
    AttributeProto, GraphProto, ModelProto, NodeProto, OperatorSetIdProto, StringStringEntryProto,
    TensorProto, TensorShapeProto, TypeProto, ValueInfoProto,
};

/// The operator set the graphs use (ONNX 1.12, 2022): supported by ONNX Runtime 1.12 and
/// later, TensorRT 8.6 and later and tract.
pub const OPSET: i64 = 17;
/// The IR version that goes with [`OPSET`].
const IR_VERSION: i64 = 8;

/// A named value of the graph: an input, an initializer or a node's output.
pub type Value = String;

/// A dimension of a graph input or output.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dim {
    /// The batch, chosen when the graph runs (the symbolic dimension `batch`).
    Batch,
    /// A fixed size.
    Fixed(usize),
}

/// An attribute of a node.
pub enum Attribute {
    Int(&'static str, i64),
    Ints(&'static str, Vec<i64>),
    Float(&'static str, f32),
    Str(&'static str, &'static str),
}

impl Attribute {
    fn into_proto(self) -> AttributeProto {
        let (name, kind) = match &self {
            Attribute::Int(name, _) => (name, AttributeType::Int),
            Attribute::Ints(name, _) => (name, AttributeType::Ints),
            Attribute::Float(name, _) => (name, AttributeType::Float),
            Attribute::Str(name, _) => (name, AttributeType::String),
        };
        let mut proto = AttributeProto {
            name: Some(name.to_string()),
            r#type: Some(kind as i32),
            ..Default::default()
        };
        match self {
            Attribute::Int(_, value) => proto.i = Some(value),
            Attribute::Ints(_, values) => proto.ints = values,
            Attribute::Float(_, value) => proto.f = Some(value),
            Attribute::Str(_, value) => proto.s = Some(value.as_bytes().to_vec()),
        }
        proto
    }
}

/// Converts sizes (always small) to the `int64` ONNX's shapes and attributes hold.
pub fn ints(values: &[usize]) -> Vec<i64> {
    values.iter().map(|&v| v as i64).collect()
}

/// A graph under construction: nodes in execution order (ONNX's requirement), initializers,
/// inputs and outputs.
#[derive(Default)]
pub struct Graph {
    nodes: Vec<NodeProto>,
    initializers: Vec<TensorProto>,
    inputs: Vec<ValueInfoProto>,
    outputs: Vec<ValueInfoProto>,
    /// Node outputs made per operator, for unique readable names (`Conv_3`).
    counts: BTreeMap<String, usize>,
    /// Small `int64` constants (shapes, axes) by value, each stored once.
    int_constants: BTreeMap<Vec<i64>, Value>,
}

impl Graph {
    /// Declares a `float32` input.
    pub fn input(&mut self, name: &str, dims: &[Dim], doc: &str) -> Value {
        self.inputs.push(value_info(name, dims, doc));
        name.to_string()
    }

    /// Declares `value` a `float32` output named `name` (an Identity node renames it).
    pub fn output(&mut self, value: &Value, name: &str, dims: &[Dim], doc: &str) {
        self.push_node("Identity", &[value], vec![], vec![name.to_string()]);
        self.outputs.push(value_info(name, dims, doc));
    }

    /// A `float32` initializer: weights, named after the layer they belong to.
    ///
    /// `values` holds `dims`' product of numbers, row-major.
    pub fn weights(&mut self, name: &str, dims: &[usize], values: Vec<f32>) -> Value {
        assert_eq!(
            values.len(),
            dims.iter().product::<usize>(),
            "{name}: the values fill the shape"
        );
        self.initializers.push(TensorProto {
            name: Some(name.to_string()),
            dims: ints(dims),
            data_type: Some(DataType::Float as i32),
            raw_data: Some(values.iter().flat_map(|v| v.to_le_bytes()).collect()),
            ..Default::default()
        });
        name.to_string()
    }

    /// A `float32` scalar constant (a rank-0 initializer, broadcast by the element-wise nodes).
    pub fn scalar(&mut self, value: f32) -> Value {
        let name = format!("scalar_{}", self.initializers.len());
        self.weights(&name, &[], vec![value])
    }

    /// A one-dimensional `int64` constant: a shape, axes or slice bounds.
    pub fn int64s(&mut self, values: &[i64]) -> Value {
        if let Some(name) = self.int_constants.get(values) {
            return name.clone();
        }
        let name = format!("ints_{}", self.int_constants.len());
        self.initializers.push(TensorProto {
            name: Some(name.clone()),
            dims: vec![values.len() as i64],
            data_type: Some(DataType::Int64 as i32),
            int64_data: values.to_vec(),
            ..Default::default()
        });
        self.int_constants.insert(values.to_vec(), name.clone());
        name
    }

    /// A node with one output, which it returns. An empty input name is an omitted optional
    /// input.
    pub fn node(&mut self, op: &str, inputs: &[&Value], attributes: Vec<Attribute>) -> Value {
        self.node_outputs(op, inputs, attributes, 1).remove(0)
    }

    /// A node with `outputs` outputs, which it returns in order.
    pub fn node_outputs(
        &mut self,
        op: &str,
        inputs: &[&Value],
        attributes: Vec<Attribute>,
        outputs: usize,
    ) -> Vec<Value> {
        let count = self.counts.entry(op.to_string()).or_default();
        let names: Vec<Value> = (0..outputs)
            .map(|output| match outputs {
                1 => format!("{op}_{count}"),
                _ => format!("{op}_{count}.{output}"),
            })
            .collect();
        *count += 1;
        self.push_node(op, inputs, attributes, names.clone());
        names
    }

    fn push_node(
        &mut self,
        op: &str,
        inputs: &[&Value],
        attributes: Vec<Attribute>,
        outputs: Vec<Value>,
    ) {
        self.nodes.push(NodeProto {
            name: Some(outputs[0].clone()),
            op_type: Some(op.to_string()),
            input: inputs.iter().map(|&i| i.clone()).collect(),
            output: outputs,
            attribute: attributes.into_iter().map(Attribute::into_proto).collect(),
            ..Default::default()
        });
    }

    /// `x` reshaped to `shape` (one entry may be -1: the batch).
    pub fn reshape(&mut self, x: &Value, shape: &[i64]) -> Value {
        let shape = self.int64s(shape);
        self.node("Reshape", &[x, &shape], vec![])
    }

    /// `x` with its dimensions permuted.
    pub fn transpose(&mut self, x: &Value, perm: &[i64]) -> Value {
        self.node(
            "Transpose",
            &[x],
            vec![Attribute::Ints("perm", perm.to_vec())],
        )
    }

    /// `x` with a dimension of size 1 inserted at `axis`.
    pub fn unsqueeze(&mut self, x: &Value, axis: i64) -> Value {
        let axes = self.int64s(&[axis]);
        self.node("Unsqueeze", &[x, &axes], vec![])
    }

    /// An element-wise binary node (`Add`, `Mul`, ...) with numpy broadcasting.
    pub fn binary(&mut self, op: &str, a: &Value, b: &Value) -> Value {
        self.node(op, &[a, b], vec![])
    }

    /// `x` reduced by `op` (`ReduceMax`, `ReduceSum`, ...) over `axis`, which stays (size 1)
    /// if `keep`. Opset 17's ReduceSum takes its axes as an input, the others as an attribute.
    pub fn reduce(&mut self, op: &str, x: &Value, axis: i64, keep: bool) -> Value {
        let keepdims = Attribute::Int("keepdims", keep as i64);
        if op == "ReduceSum" {
            let axes = self.int64s(&[axis]);
            self.node(op, &[x, &axes], vec![keepdims])
        } else {
            self.node(
                op,
                &[x],
                vec![Attribute::Ints("axes", vec![axis]), keepdims],
            )
        }
    }

    /// The model: this graph, opset [`OPSET`], and `metadata` as its metadata properties.
    pub fn into_model(self, name: &str, doc: &str, metadata: &[(String, String)]) -> ModelProto {
        ModelProto {
            ir_version: Some(IR_VERSION),
            opset_import: vec![OperatorSetIdProto {
                domain: Some(String::new()),
                version: Some(OPSET),
            }],
            producer_name: Some("recoat".into()),
            producer_version: Some(env!("CARGO_PKG_VERSION").into()),
            doc_string: Some(doc.into()),
            graph: Some(GraphProto {
                name: Some(name.into()),
                node: self.nodes,
                initializer: self.initializers,
                input: self.inputs,
                output: self.outputs,
                ..Default::default()
            }),
            metadata_props: metadata
                .iter()
                .map(|(key, value)| StringStringEntryProto {
                    key: Some(key.clone()),
                    value: Some(value.clone()),
                })
                .collect(),
            ..Default::default()
        }
    }
}

/// The bytes of an ONNX file.
pub fn encode(model: &ModelProto) -> Vec<u8> {
    model.encode_to_vec()
}

fn value_info(name: &str, dims: &[Dim], doc: &str) -> ValueInfoProto {
    let dim = |dim: &Dim| Dimension {
        value: Some(match dim {
            Dim::Batch => dimension::Value::DimParam("batch".into()),
            Dim::Fixed(size) => dimension::Value::DimValue(*size as i64),
        }),
        ..Default::default()
    };
    ValueInfoProto {
        name: Some(name.into()),
        doc_string: Some(doc.into()),
        r#type: Some(TypeProto {
            value: Some(TypeValue::TensorType(TensorType {
                elem_type: Some(DataType::Float as i32),
                shape: Some(TensorShapeProto {
                    dim: dims.iter().map(dim).collect(),
                }),
            })),
            ..Default::default()
        }),
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_graph_encodes_and_decodes_with_its_nodes_initializers_and_metadata() {
        let mut graph = Graph::default();
        let x = graph.input("x", &[Dim::Batch, Dim::Fixed(3)], "an input");
        let w = graph.weights("layer.weight", &[3, 2], vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let y = graph.node("MatMul", &[&x, &w], vec![]);
        let y = graph.reshape(&y, &[-1, 2]);
        let again = graph.int64s(&[-1, 2]);
        graph.output(&y, "y", &[Dim::Batch, Dim::Fixed(2)], "the product");
        let model = graph.into_model("test", "a test", &[("k".into(), "v".into())]);

        let decoded = ModelProto::decode(encode(&model).as_slice()).unwrap();
        let graph = decoded.graph.unwrap();
        let ops: Vec<&str> = graph.node.iter().map(|n| n.op_type()).collect();
        assert_eq!(ops, ["MatMul", "Reshape", "Identity"]);
        assert_eq!(graph.node[0].output, ["MatMul_0"]);
        assert_eq!(graph.node[1].input, ["MatMul_0", again.as_str()]);
        assert_eq!(
            graph.initializer.len(),
            2,
            "the shape constant is stored once"
        );
        let weight = &graph.initializer[0];
        assert_eq!(weight.dims, [3, 2]);
        assert_eq!(&weight.raw_data()[4..8], 2f32.to_le_bytes());
        let input_dims = match &graph.input[0].r#type.as_ref().unwrap().value {
            Some(TypeValue::TensorType(t)) => t.shape.clone().unwrap().dim,
            other => panic!("{other:?}"),
        };
        assert_eq!(
            input_dims[0].value,
            Some(dimension::Value::DimParam("batch".into()))
        );
        assert_eq!(decoded.metadata_props[0].value(), "v");
        assert_eq!(decoded.opset_import[0].version(), OPSET);
    }
}
