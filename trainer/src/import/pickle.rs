//! Python pickles decoded into plain values, never executed.
//!
//! Stable-Baselines3 stores its spaces, its `policy_kwargs` and `VecNormalize` as pickles, and
//! PyTorch stores a state dict as a pickle beside its raw tensor data. Unpickling them in Python
//! runs whatever callables they name; here every `GLOBAL` stays a name and every `REDUCE`,
//! `NEWOBJ` or `BUILD` a record of the call that would have been made ([`Object`]), which the
//! SB3 reader then matches against the few shapes it knows (an `OrderedDict` of tensors, a
//! NumPy array, a dict of attributes). Protocols 2 to 5 are read, except out-of-band buffers.

use std::collections::HashMap;
use std::rc::Rc;

/// A decoded value. Containers and call results live in the [`Pickle`]'s heap, so that a
/// memoized reference and later `SETITEMS`, `APPENDS` or `BUILD` see the same object.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// `None`.
    None,
    /// `True` or `False`.
    Bool(bool),
    /// An integer that fits 64 bits.
    Int(i64),
    /// An integer wider than 64 bits, as its little-endian two's-complement bytes (a NumPy
    /// generator's state, which nothing here reads).
    BigInt(Vec<u8>),
    /// A float.
    Float(f64),
    /// A `str`.
    Str(String),
    /// `bytes` or `bytearray`, shared (a memoized value is fetched again without a copy).
    Bytes(Rc<[u8]>),
    /// A tuple (immutable, so shared by the memo rather than copied: a pickle that refers to
    /// one tuple many times cannot blow up into copies of it).
    Tuple(Rc<[Value]>),
    /// A global named by module and qualified name, never imported.
    Global(String, String),
    /// A persistent id (PyTorch's reference to a tensor storage).
    Persistent(Box<Value>),
    /// An object in the heap.
    Ref(usize),
}

/// A container or the record of a call.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Object {
    /// What was called (`REDUCE`, `NEWOBJ`), or `None` for a list, dict or set literal.
    pub callable: Option<Value>,
    /// The call's arguments.
    pub args: Vec<Value>,
    /// Key-value pairs from `SETITEM(S)`, in order.
    pub items: Vec<(Value, Value)>,
    /// Elements from `APPEND(S)` or `ADDITEMS`, in order.
    pub elements: Vec<Value>,
    /// The state passed to `BUILD` (`__setstate__`).
    pub state: Option<Value>,
}

/// A decoded pickle: its heap and the value it returns.
#[derive(Debug, Clone)]
pub struct Pickle {
    heap: Vec<Object>,
    /// The pickled value.
    pub root: Value,
}

impl Pickle {
    /// Decodes `bytes`, or says which opcode at which offset it cannot read.
    pub fn decode(bytes: &[u8]) -> Result<Pickle, String> {
        Machine::default().run(bytes)
    }

    /// The heap object `v` refers to, if it is one.
    pub fn object(&self, v: &Value) -> Option<&Object> {
        match v {
            Value::Ref(i) => self.heap.get(*i),
            _ => None,
        }
    }

    /// The value under the string key `key` of a dict (or dict-like call result, such as an
    /// `OrderedDict`), or of the dict an object was built with: an attribute of a pickled
    /// Python object.
    pub fn field<'a>(&'a self, v: &'a Value, key: &str) -> Option<&'a Value> {
        let o = self.object(v)?;
        let is_key = |k: &Value| matches!(k, Value::Str(s) if s == key);
        if let Some((_, value)) = o.items.iter().find(|(k, _)| is_key(k)) {
            return Some(value);
        }
        match &o.state {
            Some(state @ Value::Ref(_)) => self.field(state, key),
            // `(dict_state, slots_state)`, as `copyreg` writes for objects with slots.
            Some(Value::Tuple(parts)) => parts.iter().find_map(|p| self.field(p, key)),
            _ => None,
        }
    }

    /// The global `v` calls, as `module.name`, if it is a call record.
    pub fn callable_name(&self, v: &Value) -> Option<String> {
        match self.object(v)?.callable.as_ref()? {
            Value::Global(m, n) => Some(format!("{m}.{n}")),
            _ => None,
        }
    }
}

#[derive(Default)]
struct Machine {
    stack: Vec<Value>,
    marks: Vec<usize>,
    memo: HashMap<u32, Value>,
    heap: Vec<Object>,
}

/// Reads little-endian fields from the pickle.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or_else(|| format!("pickle truncated at byte {}", self.at))?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn uint(&mut self, n: usize) -> Result<u64, String> {
        let mut v = 0u64;
        for (i, &b) in self.take(n)?.iter().enumerate() {
            v |= u64::from(b) << (8 * i);
        }
        Ok(v)
    }

    fn len(&mut self, n: usize) -> Result<usize, String> {
        let v = self.uint(n)?;
        usize::try_from(v).map_err(|_| format!("length {v} at byte {}", self.at))
    }

    fn line(&mut self) -> Result<String, String> {
        let rest = &self.bytes[self.at..];
        let end = rest
            .iter()
            .position(|&b| b == b'\n')
            .ok_or("pickle truncated in a GLOBAL")?;
        let s = String::from_utf8_lossy(&rest[..end]).into_owned();
        self.at += end + 1;
        Ok(s)
    }

    fn text(&mut self, n: usize) -> Result<String, String> {
        let len = self.len(n)?;
        String::from_utf8(self.take(len)?.to_vec()).map_err(|_| "a str that is not UTF-8".into())
    }
}

impl Machine {
    fn pop(&mut self) -> Result<Value, String> {
        self.stack
            .pop()
            .ok_or_else(|| "pickle stack underflow".into())
    }

    fn pop_mark(&mut self) -> Result<Vec<Value>, String> {
        let mark = self.marks.pop().ok_or("pickle MARK missing")?;
        if mark > self.stack.len() {
            return Err("pickle MARK past the stack".into());
        }
        Ok(self.stack.split_off(mark))
    }

    fn alloc(&mut self, o: Object) -> Value {
        self.heap.push(o);
        Value::Ref(self.heap.len() - 1)
    }

    /// The heap object on top of the stack, which `SETITEMS`, `APPENDS` and `BUILD` change.
    fn top_object(&mut self) -> Result<&mut Object, String> {
        match self.stack.last() {
            Some(Value::Ref(i)) => Ok(&mut self.heap[*i]),
            _ => Err("pickle: items added to something that is not an object".into()),
        }
    }

    fn call(&mut self, callable: Value, args: Value) -> Result<Value, String> {
        let args = match args {
            Value::Tuple(a) => a.to_vec(),
            _ => return Err("pickle: a call whose arguments are not a tuple".into()),
        };
        Ok(self.alloc(Object {
            callable: Some(callable),
            args,
            ..Object::default()
        }))
    }

    fn run(mut self, bytes: &[u8]) -> Result<Pickle, String> {
        let mut r = Reader { bytes, at: 0 };
        loop {
            let at = r.at;
            let op = r.take(1)?[0];
            match op {
                0x80 => {
                    r.take(1)?;
                }
                0x95 => {
                    r.take(8)?;
                }
                b'.' => {
                    let root = self.pop()?;
                    return Ok(Pickle {
                        heap: self.heap,
                        root,
                    });
                }
                b'(' => self.marks.push(self.stack.len()),
                b'0' => {
                    self.pop()?;
                }
                b'1' => {
                    self.pop_mark()?;
                }
                b'2' => {
                    let top = self.stack.last().cloned().ok_or("pickle DUP on empty")?;
                    self.stack.push(top);
                }
                b'N' => self.stack.push(Value::None),
                0x88 => self.stack.push(Value::Bool(true)),
                0x89 => self.stack.push(Value::Bool(false)),
                b'J' => {
                    let v = r.uint(4)? as u32 as i32;
                    self.stack.push(Value::Int(v.into()));
                }
                b'K' => {
                    let v = r.uint(1)?;
                    self.stack.push(Value::Int(v as i64));
                }
                b'M' => {
                    let v = r.uint(2)?;
                    self.stack.push(Value::Int(v as i64));
                }
                0x8a | 0x8b => {
                    let n = r.len(if op == 0x8a { 1 } else { 4 })?;
                    let digits = r.take(n)?;
                    if n > 8 {
                        self.stack.push(Value::BigInt(digits.to_vec()));
                        continue;
                    }
                    let mut v: i64 = 0;
                    for (i, &b) in digits.iter().enumerate() {
                        v |= i64::from(b) << (8 * i);
                    }
                    if n > 0 && n < 8 && digits[n - 1] & 0x80 != 0 {
                        v -= 1i64 << (8 * n);
                    }
                    self.stack.push(Value::Int(v));
                }
                b'G' => {
                    let b = r.take(8)?;
                    let v = f64::from_be_bytes(b.try_into().expect("8 bytes"));
                    self.stack.push(Value::Float(v));
                }
                b'X' => {
                    let s = r.text(4)?;
                    self.stack.push(Value::Str(s));
                }
                0x8c => {
                    let s = r.text(1)?;
                    self.stack.push(Value::Str(s));
                }
                0x8d => {
                    let s = r.text(8)?;
                    self.stack.push(Value::Str(s));
                }
                b'B' | b'C' | 0x8e | 0x96 | b'T' | b'U' => {
                    let width = match op {
                        b'C' | b'U' => 1,
                        b'B' | b'T' => 4,
                        _ => 8,
                    };
                    let n = r.len(width)?;
                    let b = r.take(n)?.to_vec();
                    self.stack.push(Value::Bytes(b.into()));
                }
                b')' => self.stack.push(Value::Tuple(Rc::new([]))),
                b't' => {
                    let items = self.pop_mark()?;
                    self.stack.push(Value::Tuple(items.into()));
                }
                0x85..=0x87 => {
                    let n = usize::from(op - 0x84);
                    if self.stack.len() < n {
                        return Err("pickle stack underflow".into());
                    }
                    let items = self.stack.split_off(self.stack.len() - n);
                    self.stack.push(Value::Tuple(items.into()));
                }
                b']' | b'}' | 0x8f => {
                    let o = self.alloc(Object::default());
                    self.stack.push(o);
                }
                b'l' | 0x91 => {
                    let elements = self.pop_mark()?;
                    let o = self.alloc(Object {
                        elements,
                        ..Object::default()
                    });
                    self.stack.push(o);
                }
                b'd' => {
                    let flat = self.pop_mark()?;
                    let items = pairs(flat)?;
                    let o = self.alloc(Object {
                        items,
                        ..Object::default()
                    });
                    self.stack.push(o);
                }
                b'a' => {
                    let v = self.pop()?;
                    self.top_object()?.elements.push(v);
                }
                b'e' | 0x90 => {
                    let vs = self.pop_mark()?;
                    self.top_object()?.elements.extend(vs);
                }
                b's' => {
                    let v = self.pop()?;
                    let k = self.pop()?;
                    self.top_object()?.items.push((k, v));
                }
                b'u' => {
                    let flat = self.pop_mark()?;
                    let items = pairs(flat)?;
                    self.top_object()?.items.extend(items);
                }
                b'c' => {
                    let module = r.line()?;
                    let name = r.line()?;
                    self.stack.push(Value::Global(module, name));
                }
                0x93 => {
                    let name = self.pop()?;
                    let module = self.pop()?;
                    let (Value::Str(m), Value::Str(n)) = (module, name) else {
                        return Err(format!("pickle STACK_GLOBAL of non-strings at byte {at}"));
                    };
                    self.stack.push(Value::Global(m, n));
                }
                b'R' | 0x81 => {
                    let args = self.pop()?;
                    let callable = self.pop()?;
                    let v = self.call(callable, args)?;
                    self.stack.push(v);
                }
                0x92 => {
                    let _kwargs = self.pop()?;
                    let args = self.pop()?;
                    let callable = self.pop()?;
                    let v = self.call(callable, args)?;
                    self.stack.push(v);
                }
                b'b' => {
                    let state = self.pop()?;
                    self.top_object()?.state = Some(state);
                }
                b'Q' => {
                    let id = self.pop()?;
                    self.stack.push(Value::Persistent(Box::new(id)));
                }
                b'q' | b'r' | 0x94 => {
                    let key = match op {
                        b'q' => r.uint(1)? as u32,
                        b'r' => r.uint(4)? as u32,
                        _ => self.memo.len() as u32,
                    };
                    let top = self.stack.last().cloned().ok_or("pickle PUT on empty")?;
                    self.memo.insert(key, top);
                }
                b'h' | b'j' => {
                    let key = r.uint(if op == b'h' { 1 } else { 4 })? as u32;
                    let v = self
                        .memo
                        .get(&key)
                        .cloned()
                        .ok_or_else(|| format!("pickle GET of unknown memo {key}"))?;
                    self.stack.push(v);
                }
                _ => {
                    return Err(format!(
                        "pickle opcode 0x{op:02x} at byte {at} is not supported"
                    ));
                }
            }
        }
    }
}

fn pairs(flat: Vec<Value>) -> Result<Vec<(Value, Value)>, String> {
    if !flat.len().is_multiple_of(2) {
        return Err("pickle SETITEMS with an odd number of values".into());
    }
    let mut it = flat.into_iter();
    let mut out = Vec::new();
    while let (Some(k), Some(v)) = (it.next(), it.next()) {
        out.push((k, v));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `pickle.dumps({"a": [1, 2.5], "b": ("x", None, True)}, protocol=2)` from CPython 3.11.
    const DICT_P2: &[u8] = b"\x80\x02}q\x00(X\x01\x00\x00\x00aq\x01]q\x02(K\x01G@\x04\x00\x00\x00\x00\x00\x00eX\x01\x00\x00\x00bq\x03X\x01\x00\x00\x00xq\x04N\x88\x87q\x05u.";

    #[test]
    fn a_protocol_2_dict_decodes_to_its_values() {
        let p = Pickle::decode(DICT_P2).unwrap();
        let a = p.field(&p.root, "a").unwrap();
        assert_eq!(
            p.object(a).unwrap().elements,
            vec![Value::Int(1), Value::Float(2.5)]
        );
        assert_eq!(
            p.field(&p.root, "b"),
            Some(&Value::Tuple(
                vec![Value::Str("x".into()), Value::None, Value::Bool(true)].into()
            ))
        );
    }

    /// Random bytes and random single-byte changes of a real pickle decode or are refused;
    /// nothing panics.
    #[test]
    fn random_input_never_panics() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(27);
        for _ in 0..20_000 {
            let mut bytes = DICT_P2.to_vec();
            let at = rng.random_range(0..bytes.len());
            bytes[at] = rng.random();
            let _ = Pickle::decode(&bytes);
            let noise: Vec<u8> = (0..rng.random_range(0..64)).map(|_| rng.random()).collect();
            let _ = Pickle::decode(&noise);
        }
    }

    #[test]
    fn truncated_and_unknown_input_is_refused_not_panicked_on() {
        for n in 0..DICT_P2.len() - 1 {
            assert!(
                Pickle::decode(&DICT_P2[..n]).is_err(),
                "prefix of {n} bytes"
            );
        }
        let err = Pickle::decode(b"\x80\x02\xff.").unwrap_err();
        assert!(err.contains("0xff"), "{err}");
    }
}
