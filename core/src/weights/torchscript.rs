//! Reader for upstream PyTorch files (TorchScript `.jit`/`.pt` zips and `torch.save` zips):
//! enough of zip and pickle to find each tensor's storage, shape and stride, in module order.
//!
//! The archive is `<name>/data.pkl` (a pickle of the module object whose attributes hold the
//! tensors) plus `<name>/data/<key>` raw little-endian storages, all stored uncompressed. The
//! pickle is run on a small, bounded virtual machine that understands only the opcodes such files
//! use; each tensor is a `torch._utils._rebuild_tensor_v2(persistent storage, offset, size,
//! stride, …)` call. Tensor names are the attribute path (`0.weight`, `2.bias`, …).
//! Limits (input size, operation count, traversal size and depth) keep hostile files from
//! causing large allocations or hangs.

use super::owned::{OwnedTensor, OwnedTensors};
use super::{Shape, WeightError};
use std::rc::Rc;
use std::string::String;
use std::vec::Vec;

const E_ZIP: WeightError = WeightError::Format("torchscript: malformed zip archive");
const E_PKL: WeightError = WeightError::Format("torchscript: unsupported or malformed data.pkl");
const E_TENSOR: WeightError = WeightError::Format("torchscript: tensor does not fit its storage");

/// Most pickle operations run, values reachable in the traversal, and nesting depth.
const MAX_OPS: usize = 100_000;
const MAX_NODES: usize = 1 << 16;
const MAX_DEPTH: usize = 64;
/// Most entries in one tuple, list or dict, and most values on the pickle stack.
const MAX_ITEMS: usize = 1024;
const MAX_STACK: usize = 1 << 16;

// ---------------------------------------------------------------- zip (stored entries only)

struct Entry<'a> {
    name: &'a str,
    method: u16,
    data: &'a [u8],
}

fn le16(b: &[u8], at: usize) -> Result<usize, WeightError> {
    let s = b.get(at..at + 2).ok_or(E_ZIP)?;
    Ok(u16::from_le_bytes([s[0], s[1]]) as usize)
}
fn le32(b: &[u8], at: usize) -> Result<usize, WeightError> {
    let s = b.get(at..at + 4).ok_or(E_ZIP)?;
    Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]) as usize)
}

fn zip_entries(zip: &[u8]) -> Result<Vec<Entry<'_>>, WeightError> {
    // End of central directory: 22 bytes + comment (≤ 65535), found from the end.
    let min_start = zip.len().saturating_sub(22 + 0xFFFF);
    let eocd = (min_start..=zip.len().saturating_sub(22))
        .rev()
        .find(|&i| zip[i..].starts_with(&[0x50, 0x4b, 0x05, 0x06]))
        .ok_or(E_ZIP)?;
    let count = le16(zip, eocd + 10)?;
    let cd_size = le32(zip, eocd + 12)?;
    let cd_offset = le32(zip, eocd + 16)?;
    if count == 0xFFFF || cd_offset == 0xFFFF_FFFF {
        return Err(WeightError::Format(
            "torchscript: zip64 archives are not supported",
        ));
    }
    let cd = zip
        .get(cd_offset..cd_offset.checked_add(cd_size).ok_or(E_ZIP)?)
        .ok_or(E_ZIP)?;
    let mut entries = Vec::new();
    let mut p = 0usize;
    for _ in 0..count {
        if !cd
            .get(p..)
            .is_some_and(|s| s.starts_with(&[0x50, 0x4b, 0x01, 0x02]))
        {
            return Err(E_ZIP);
        }
        let method = le16(cd, p + 10)? as u16;
        let csize = le32(cd, p + 20)?;
        let name_len = le16(cd, p + 28)?;
        let extra_len = le16(cd, p + 30)?;
        let comment_len = le16(cd, p + 32)?;
        let local = le32(cd, p + 42)?;
        let name = cd.get(p + 46..p + 46 + name_len).ok_or(E_ZIP)?;
        let name = core::str::from_utf8(name).map_err(|_| E_ZIP)?;
        if !zip
            .get(local..)
            .is_some_and(|s| s.starts_with(&[0x50, 0x4b, 0x03, 0x04]))
        {
            return Err(E_ZIP);
        }
        let data_start = local + 30 + le16(zip, local + 26)? + le16(zip, local + 28)?;
        let data = zip
            .get(data_start..data_start.checked_add(csize).ok_or(E_ZIP)?)
            .ok_or(E_ZIP)?;
        entries.push(Entry { name, method, data });
        p += 46 + name_len + extra_len + comment_len;
    }
    Ok(entries)
}

// ---------------------------------------------------------------- pickle

#[derive(Debug)]
enum Value {
    None,
    Bool(bool),
    Int(i64),
    #[allow(dead_code)] // parsed so the stack stays in step; no tensor field is a float
    Float(f64),
    Str(String),
    Tuple(Vec<Rc<Value>>),
    List(Vec<Rc<Value>>),
    Dict(Vec<(Rc<Value>, Rc<Value>)>),
    Global(String, String),
    /// An object of a class, with the state given by BUILD (a dict, usually).
    Object(Rc<Value>, Option<Rc<Value>>),
    /// The persistent id of a storage: (key, dtype name).
    Storage {
        key: String,
        dtype: String,
    },
    Tensor {
        key: String,
        dtype: String,
        offset: usize,
        size: Vec<usize>,
        stride: Vec<usize>,
    },
    Mark,
}

fn as_int(v: &Value) -> Option<i64> {
    match v {
        Value::Int(i) => Some(*i),
        Value::Bool(b) => Some(*b as i64),
        _ => None,
    }
}

fn usize_tuple(v: &Value) -> Option<Vec<usize>> {
    match v {
        Value::Tuple(items) => items
            .iter()
            .map(|i| as_int(i).and_then(|x| usize::try_from(x).ok()))
            .collect(),
        _ => None,
    }
}

struct Machine<'a> {
    code: &'a [u8],
    pos: usize,
    stack: Vec<Rc<Value>>,
    memo: Vec<Option<Rc<Value>>>,
}

impl<'a> Machine<'a> {
    fn byte(&mut self) -> Result<u8, WeightError> {
        let b = *self.code.get(self.pos).ok_or(E_PKL)?;
        self.pos += 1;
        Ok(b)
    }
    fn bytes(&mut self, n: usize) -> Result<&'a [u8], WeightError> {
        let s = self
            .code
            .get(self.pos..self.pos.checked_add(n).ok_or(E_PKL)?)
            .ok_or(E_PKL)?;
        self.pos += n;
        Ok(s)
    }
    fn line(&mut self) -> Result<&'a str, WeightError> {
        let rest = self.code.get(self.pos..).ok_or(E_PKL)?;
        let n = rest.iter().position(|&c| c == b'\n').ok_or(E_PKL)?;
        let s = core::str::from_utf8(&rest[..n]).map_err(|_| E_PKL)?;
        self.pos += n + 1;
        Ok(s)
    }
    fn uint(&mut self, n: usize) -> Result<usize, WeightError> {
        let b = self.bytes(n)?;
        Ok(b.iter()
            .rev()
            .fold(0usize, |acc, &x| (acc << 8) | x as usize))
    }
    fn pop(&mut self) -> Result<Rc<Value>, WeightError> {
        self.stack.pop().ok_or(E_PKL)
    }
    fn push(&mut self, v: Value) {
        self.stack.push(Rc::new(v));
    }
    fn check_limits(&self) -> Result<(), WeightError> {
        if self.stack.len() > MAX_STACK {
            return Err(WeightError::Format("torchscript: data.pkl stack too deep"));
        }
        Ok(())
    }
    /// Pops everything down to the last MARK.
    fn pop_mark(&mut self) -> Result<Vec<Rc<Value>>, WeightError> {
        let m = self
            .stack
            .iter()
            .rposition(|v| matches!(**v, Value::Mark))
            .ok_or(E_PKL)?;
        let items = self.stack.split_off(m + 1);
        self.stack.pop();
        if items.len() > MAX_ITEMS {
            return Err(E_PKL);
        }
        Ok(items)
    }
    fn memo_put(&mut self, idx: usize) -> Result<(), WeightError> {
        // The memo can only grow by one entry per opcode byte, bounding it by the input size.
        if idx > self.code.len() {
            return Err(E_PKL);
        }
        let top = self.stack.last().ok_or(E_PKL)?.clone();
        if self.memo.len() <= idx {
            self.memo.resize(idx + 1, None);
        }
        self.memo[idx] = Some(top);
        Ok(())
    }
    fn memo_get(&mut self, idx: usize) -> Result<(), WeightError> {
        let v = self.memo.get(idx).and_then(|v| v.clone()).ok_or(E_PKL)?;
        self.stack.push(v);
        Ok(())
    }

    fn run(mut self) -> Result<Rc<Value>, WeightError> {
        for _ in 0..MAX_OPS {
            self.check_limits()?;
            let op = self.byte()?;
            match op {
                0x80 => {
                    self.byte()?; // PROTO n
                }
                0x95 => {
                    self.bytes(8)?; // FRAME
                }
                b'.' => return self.pop(), // STOP
                b'(' => self.push(Value::Mark),
                b'N' => self.push(Value::None),
                0x88 => self.push(Value::Bool(true)),
                0x89 => self.push(Value::Bool(false)),
                b'K' => {
                    let v = self.uint(1)?;
                    self.push(Value::Int(v as i64))
                }
                b'M' => {
                    let v = self.uint(2)?;
                    self.push(Value::Int(v as i64))
                }
                b'J' => {
                    let v = self.uint(4)? as u32 as i32;
                    self.push(Value::Int(v as i64))
                }
                0x8a => {
                    // LONG1: little-endian two's complement, up to 8 bytes here.
                    let n = self.uint(1)?;
                    if n > 8 {
                        return Err(E_PKL);
                    }
                    let b = self.bytes(n)?;
                    let mut v: i64 = if b.last().is_some_and(|&x| x & 0x80 != 0) {
                        -1
                    } else {
                        0
                    };
                    for &x in b.iter().rev() {
                        v = (v << 8) | x as i64;
                    }
                    self.push(Value::Int(v))
                }
                b'G' => {
                    let b = self.bytes(8)?;
                    let mut a = [0u8; 8];
                    a.copy_from_slice(b);
                    self.push(Value::Float(f64::from_be_bytes(a)))
                }
                b'X' | 0x8c => {
                    let n = if op == b'X' {
                        self.uint(4)?
                    } else {
                        self.uint(1)?
                    };
                    let s = core::str::from_utf8(self.bytes(n)?).map_err(|_| E_PKL)?;
                    self.push(Value::Str(s.into()))
                }
                b'C' | b'B' => {
                    let n = if op == b'C' {
                        self.uint(1)?
                    } else {
                        self.uint(4)?
                    };
                    self.bytes(n)?;
                    self.push(Value::None)
                }
                b')' => self.push(Value::Tuple(Vec::new())),
                b']' => self.push(Value::List(Vec::new())),
                b'}' => self.push(Value::Dict(Vec::new())),
                b't' => {
                    let items = self.pop_mark()?;
                    self.push(Value::Tuple(items))
                }
                0x85..=0x87 => {
                    let n = (op - 0x84) as usize;
                    if self.stack.len() < n {
                        return Err(E_PKL);
                    }
                    let items = self.stack.split_off(self.stack.len() - n);
                    self.push(Value::Tuple(items))
                }
                b'q' => {
                    let i = self.uint(1)?;
                    self.memo_put(i)?
                }
                b'r' => {
                    let i = self.uint(4)?;
                    self.memo_put(i)?
                }
                0x94 => {
                    let i = self.memo.len();
                    self.memo_put(i)?
                }
                b'h' => {
                    let i = self.uint(1)?;
                    self.memo_get(i)?
                }
                b'j' => {
                    let i = self.uint(4)?;
                    self.memo_get(i)?
                }
                b'c' => {
                    let module = self.line()?.into();
                    let name = self.line()?.into();
                    self.push(Value::Global(module, name))
                }
                0x93 => {
                    // STACK_GLOBAL
                    let name = self.pop()?;
                    let module = self.pop()?;
                    match (&*module, &*name) {
                        (Value::Str(m), Value::Str(n)) => {
                            self.push(Value::Global(m.clone(), n.clone()))
                        }
                        _ => return Err(E_PKL),
                    }
                }
                b'a' => {
                    let item = self.pop()?;
                    self.extend_list(std::vec![item])?
                }
                b'e' => {
                    let items = self.pop_mark()?;
                    self.extend_list(items)?
                }
                b's' => {
                    let v = self.pop()?;
                    let k = self.pop()?;
                    self.extend_dict(std::vec![k, v])?
                }
                b'u' => {
                    let items = self.pop_mark()?;
                    self.extend_dict(items)?
                }
                b'Q' => {
                    let pid = self.pop()?;
                    self.push(persistent_storage(&pid)?)
                }
                0x81 => {
                    // NEWOBJ cls args
                    let _args = self.pop()?;
                    let cls = self.pop()?;
                    self.push(Value::Object(cls, None))
                }
                b'R' => {
                    let args = self.pop()?;
                    let callable = self.pop()?;
                    let v = reduce(&callable, &args)?;
                    self.push(v)
                }
                b'b' => {
                    let state = self.pop()?;
                    let obj = self.pop()?;
                    match &*obj {
                        Value::Object(cls, _) => self.push(Value::Object(cls.clone(), Some(state))),
                        _ => self.stack.push(obj), // BUILD on a non-object: keep it as is.
                    }
                }
                _ => return Err(E_PKL),
            }
        }
        Err(WeightError::Format("torchscript: data.pkl runs too long"))
    }

    fn extend_list(&mut self, items: Vec<Rc<Value>>) -> Result<(), WeightError> {
        let top = self.pop()?;
        let mut list = match Rc::try_unwrap(top) {
            Ok(Value::List(l)) => l,
            Err(shared) => match &*shared {
                Value::List(l) => l.clone(),
                _ => return Err(E_PKL),
            },
            Ok(_) => return Err(E_PKL),
        };
        list.extend(items);
        if list.len() > MAX_ITEMS {
            return Err(E_PKL);
        }
        self.push(Value::List(list));
        Ok(())
    }

    fn extend_dict(&mut self, items: Vec<Rc<Value>>) -> Result<(), WeightError> {
        if !items.len().is_multiple_of(2) {
            return Err(E_PKL);
        }
        let top = self.pop()?;
        // A memoised dict is shared; copy its entries (Rc handles) only then.
        let mut dict = match Rc::try_unwrap(top) {
            Ok(Value::Dict(d)) => d,
            Err(shared) => match &*shared {
                Value::Dict(d) => d.clone(),
                _ => return Err(E_PKL),
            },
            Ok(_) => return Err(E_PKL),
        };
        let mut it = items.into_iter();
        while let (Some(k), Some(v)) = (it.next(), it.next()) {
            dict.push((k, v));
        }
        if dict.len() > MAX_ITEMS {
            return Err(E_PKL);
        }
        self.push(Value::Dict(dict));
        Ok(())
    }
}

/// `('storage', torch.FloatStorage, key, location, numel)`.
fn persistent_storage(pid: &Value) -> Result<Value, WeightError> {
    let Value::Tuple(items) = pid else {
        return Err(E_PKL);
    };
    match items.as_slice() {
        [kind, class, key, _location, _numel] => match (&**kind, &**class, &**key) {
            (Value::Str(k), Value::Global(_, dtype), Value::Str(key)) if k == "storage" => {
                Ok(Value::Storage {
                    key: key.clone(),
                    dtype: dtype.clone(),
                })
            }
            _ => Err(E_PKL),
        },
        _ => Err(E_PKL),
    }
}

fn reduce(callable: &Value, args: &Value) -> Result<Value, WeightError> {
    let Value::Global(module, name) = callable else {
        return Ok(Value::None);
    };
    let Value::Tuple(a) = args else {
        return Err(E_PKL);
    };
    match (module.as_str(), name.as_str()) {
        ("torch._utils", "_rebuild_tensor_v2") | ("torch._utils", "_rebuild_tensor") => {
            let (Some(storage), Some(offset), Some(size), Some(stride)) =
                (a.first(), a.get(1), a.get(2), a.get(3))
            else {
                return Err(E_PKL);
            };
            let Value::Storage { key, dtype } = &**storage else {
                return Err(E_PKL);
            };
            let offset = as_int(offset)
                .and_then(|o| usize::try_from(o).ok())
                .ok_or(E_PKL)?;
            let size = usize_tuple(size).ok_or(E_PKL)?;
            let stride = usize_tuple(stride).ok_or(E_PKL)?;
            Ok(Value::Tensor {
                key: key.clone(),
                dtype: dtype.clone(),
                offset,
                size,
                stride,
            })
        }
        ("collections", "OrderedDict") => Ok(Value::Dict(Vec::new())),
        _ => Ok(Value::Object(Rc::new(callable_clone(callable)), None)),
    }
}

fn callable_clone(v: &Value) -> Value {
    match v {
        Value::Global(m, n) => Value::Global(m.clone(), n.clone()),
        _ => Value::None,
    }
}

struct FoundTensor {
    name: String,
    key: String,
    dtype: String,
    offset: usize,
    size: Vec<usize>,
    stride: Vec<usize>,
}

/// Depth-first walk collecting tensors with their attribute paths, in file order.
fn collect(
    v: &Value,
    path: &str,
    depth: usize,
    budget: &mut usize,
    out: &mut Vec<FoundTensor>,
) -> Result<(), WeightError> {
    if depth > MAX_DEPTH || *budget == 0 {
        return Err(WeightError::Format(
            "torchscript: module structure too large or too deep",
        ));
    }
    *budget -= 1;
    match v {
        Value::Tensor {
            key,
            dtype,
            offset,
            size,
            stride,
        } => out.push(FoundTensor {
            name: path.into(),
            key: key.clone(),
            dtype: dtype.clone(),
            offset: *offset,
            size: size.clone(),
            stride: stride.clone(),
        }),
        Value::Object(_, Some(state)) => collect(state, path, depth + 1, budget, out)?,
        Value::Dict(items) => {
            for (k, val) in items {
                let key = match &**k {
                    Value::Str(s) => s.clone(),
                    Value::Int(i) => std::format!("{i}"),
                    _ => continue,
                };
                let child = if path.is_empty() {
                    key
                } else {
                    std::format!("{path}.{key}")
                };
                collect(val, &child, depth + 1, budget, out)?;
            }
        }
        Value::Tuple(items) | Value::List(items) => {
            for (i, val) in items.iter().enumerate() {
                let child = if path.is_empty() {
                    std::format!("{i}")
                } else {
                    std::format!("{path}.{i}")
                };
                collect(val, &child, depth + 1, budget, out)?;
            }
        }
        _ => {}
    }
    Ok(())
}

/// Reads every f32 tensor of a PyTorch zip, named by attribute path, in module order.
pub fn read(zip: &[u8]) -> Result<OwnedTensors, WeightError> {
    let entries = zip_entries(zip)?;
    let pkl = entries
        .iter()
        .find(|e| e.name.ends_with("/data.pkl") && e.name.matches('/').count() == 1)
        .ok_or(WeightError::Format(
            "torchscript: no <archive>/data.pkl in the zip",
        ))?;
    if pkl.method != 0 {
        return Err(WeightError::Format(
            "torchscript: compressed data.pkl is not supported",
        ));
    }
    let root_dir = &pkl.name[..pkl.name.len() - "data.pkl".len()];
    let machine = Machine {
        code: pkl.data,
        pos: 0,
        stack: Vec::new(),
        memo: Vec::new(),
    };
    let root = machine.run()?;
    let mut found = Vec::new();
    let mut budget = MAX_NODES;
    collect(&root, "", 0, &mut budget, &mut found)?;

    let mut out = OwnedTensors::default();
    for (index, t) in found.into_iter().enumerate() {
        if t.dtype != "FloatStorage" {
            return Err(WeightError::UnsupportedDtype { index });
        }
        let shape = Shape::new(&t.size).ok_or(WeightError::BadTensor { index })?;
        let numel = shape.numel().ok_or(WeightError::BadTensor { index })?;
        // Only contiguous row-major tensors (what nn.Linear parameters are).
        let mut expect = 1usize;
        for (d, s) in t.size.iter().zip(&t.stride).rev() {
            if *d > 1 && *s != expect {
                return Err(WeightError::Format("torchscript: non-contiguous tensor"));
            }
            expect = expect.saturating_mul(*d);
        }
        let storage_name = std::format!("{root_dir}data/{}", t.key);
        let storage =
            entries
                .iter()
                .find(|e| e.name == storage_name)
                .ok_or(WeightError::Format(
                    "torchscript: tensor storage missing from the zip",
                ))?;
        if storage.method != 0 {
            return Err(WeightError::Format(
                "torchscript: compressed tensor storage is not supported",
            ));
        }
        let start = t.offset.checked_mul(4).ok_or(E_TENSOR)?;
        let end = start
            .checked_add(numel.checked_mul(4).ok_or(E_TENSOR)?)
            .ok_or(E_TENSOR)?;
        let raw = storage.data.get(start..end).ok_or(E_TENSOR)?;
        let data = raw
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        out.tensors.push(OwnedTensor {
            name: t.name,
            shape,
            data,
        });
    }
    if out.tensors.is_empty() {
        return Err(WeightError::Format("torchscript: no tensors found"));
    }
    Ok(out)
}
