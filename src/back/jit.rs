//! Native code for vector fields and template bases, compiled with
//! Cranelift.
//!
//! The generated function has the C signature
//! `void f(const double *x, const double *p, double *out)`. Lowering walks
//! the canonical expression DAG with a memo keyed by the expression itself,
//! so every common subexpression is computed once (and every input loaded
//! once). Integer powers become multiplications by square-and-multiply, in
//! the same order as [`super::function::powi`], so that the interpreter and
//! the JIT round identically. `sin(u)` and `cos(u)` of the same `u` are
//! computed by one call to the C library's `sincos`. Transcendental functions
//! call the platform libm, the same routines the interpreter uses.

use super::function::{CompileError, FunctionSpec, VectorFunction};
use crate::symbolic::expr::{Expr, Func, call};
use crate::symbolic::rational::{as_small_integer, to_f64};
use cranelift_codegen::ir::{
    AbiParam, InstBuilder, MemFlagsData, StackSlotData, StackSlotKind, Value, types,
};
use cranelift_codegen::settings::{self, Configurable};
use cranelift_frontend::{FunctionBuilder, FunctionBuilderContext};
use cranelift_jit::{JITBuilder, JITModule};
use cranelift_module::{FuncId, Linkage, Module, default_libcall_names};
use std::collections::{HashMap, HashSet};

unsafe extern "C" {
    fn sin(x: f64) -> f64;
    fn cos(x: f64) -> f64;
    fn tan(x: f64) -> f64;
    fn exp(x: f64) -> f64;
    fn log(x: f64) -> f64;
    fn atan(x: f64) -> f64;
    fn tanh(x: f64) -> f64;
    fn atan2(y: f64, x: f64) -> f64;
    fn pow(x: f64, y: f64) -> f64;
    fn sincos(x: f64, s: *mut f64, c: *mut f64);
}

type RawFn = unsafe extern "C" fn(*const f64, *const f64, *mut f64);

/// A JIT-compiled [`VectorFunction`]. The machine code lives as long as
/// this value.
pub struct Jit {
    _module: JITModule,
    code: RawFn,
    x_len: usize,
    p_len: usize,
    out_len: usize,
}

impl std::fmt::Debug for Jit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Jit({} -> {})", self.x_len, self.out_len)
    }
}

fn err(e: impl std::fmt::Display) -> CompileError {
    CompileError(format!("JIT: {e}"))
}

/// The imported C functions, by name, with their symbol addresses.
fn imports() -> Vec<(&'static str, *const u8)> {
    vec![
        ("sin", sin as *const u8),
        ("cos", cos as *const u8),
        ("tan", tan as *const u8),
        ("exp", exp as *const u8),
        ("log", log as *const u8),
        ("atan", atan as *const u8),
        ("tanh", tanh as *const u8),
        ("atan2", atan2 as *const u8),
        ("pow", pow as *const u8),
        ("sincos", sincos as *const u8),
    ]
}

impl Jit {
    /// Compiles `spec` to native code.
    pub fn compile(spec: &FunctionSpec) -> Result<Jit, CompileError> {
        // Reject unknown variables and coefficients with the interpreter's messages.
        super::function::Interpreter::new(spec)?;
        let mut flags = settings::builder();
        flags.set("opt_level", "speed").map_err(err)?;
        flags.set("use_colocated_libcalls", "false").map_err(err)?;
        flags.set("is_pic", "false").map_err(err)?;
        let isa = cranelift_native::builder()
            .map_err(err)?
            .finish(settings::Flags::new(flags))
            .map_err(err)?;
        let mut builder = JITBuilder::with_isa(isa, default_libcall_names());
        for (name, ptr) in imports() {
            builder.symbol(name, ptr);
        }
        let mut module = JITModule::new(builder);
        let ptr = module.target_config().pointer_type();

        let mut unary = module.make_signature();
        unary.params.push(AbiParam::new(types::F64));
        unary.returns.push(AbiParam::new(types::F64));
        let mut binary = module.make_signature();
        binary.params.push(AbiParam::new(types::F64));
        binary.params.push(AbiParam::new(types::F64));
        binary.returns.push(AbiParam::new(types::F64));
        let mut pair = module.make_signature();
        pair.params.push(AbiParam::new(types::F64));
        pair.params.push(AbiParam::new(ptr));
        pair.params.push(AbiParam::new(ptr));
        let mut ids: HashMap<&'static str, FuncId> = HashMap::new();
        for (name, _) in imports() {
            let sig = match name {
                "atan2" | "pow" => &binary,
                "sincos" => &pair,
                _ => &unary,
            };
            ids.insert(
                name,
                module
                    .declare_function(name, Linkage::Import, sig)
                    .map_err(err)?,
            );
        }

        let mut sig = module.make_signature();
        for _ in 0..3 {
            sig.params.push(AbiParam::new(ptr));
        }
        let id = module
            .declare_function("reachbc_field", Linkage::Local, &sig)
            .map_err(err)?;
        let mut ctx = module.make_context();
        ctx.func.signature = sig;
        let mut fctx = FunctionBuilderContext::new();
        {
            let mut b = FunctionBuilder::new(&mut ctx.func, &mut fctx);
            let block = b.create_block();
            b.append_block_params_for_function_params(block);
            b.switch_to_block(block);
            let params = b.block_params(block).to_vec();
            let mut refs = HashMap::new();
            for (name, fid) in &ids {
                refs.insert(*name, module.declare_func_in_func(*fid, b.func));
            }
            let slot =
                b.create_sized_stack_slot(StackSlotData::new(StackSlotKind::ExplicitSlot, 16, 3));
            let mut lower = Lower {
                b,
                memo: HashMap::new(),
                spec,
                x: params[0],
                p: params[1],
                refs,
                paired: paired_arguments(&spec.outputs),
                slot,
                ptr,
            };
            let outputs: Vec<Value> = spec.outputs.iter().map(|e| lower.value(e)).collect();
            for (k, v) in outputs.into_iter().enumerate() {
                lower
                    .b
                    .ins()
                    .store(MemFlagsData::trusted(), v, params[2], (8 * k) as i32);
            }
            lower.b.ins().return_(&[]);
            lower.b.seal_all_blocks();
            lower.b.finalize(module.target_config());
        }
        module.define_function(id, &mut ctx).map_err(err)?;
        module.clear_context(&mut ctx);
        module.finalize_definitions().map_err(err)?;
        let raw = module.get_finalized_function(id);
        // SAFETY: `raw` is the entry of the function defined above with the
        // signature (ptr, ptr, ptr) -> () in the platform's C calling convention.
        let code = unsafe { std::mem::transmute::<*const u8, RawFn>(raw) };
        Ok(Jit {
            _module: module,
            code,
            x_len: spec.x.len(),
            p_len: spec.p.len(),
            out_len: spec.outputs.len(),
        })
    }
}

/// Arguments `u` for which both `sin(u)` and `cos(u)` occur.
fn paired_arguments(outputs: &[Expr]) -> HashSet<Expr> {
    let (mut s, mut c) = (HashSet::new(), HashSet::new());
    for e in outputs {
        e.walk(&mut |n| {
            if let Expr::Call(f, args) = n {
                match f {
                    Func::Sin => {
                        s.insert(args[0].clone());
                    }
                    Func::Cos => {
                        c.insert(args[0].clone());
                    }
                    _ => {}
                }
            }
        });
    }
    s.intersection(&c).cloned().collect()
}

struct Lower<'a, 'b> {
    b: FunctionBuilder<'b>,
    memo: HashMap<Expr, Value>,
    spec: &'a FunctionSpec,
    x: Value,
    p: Value,
    refs: HashMap<&'static str, cranelift_codegen::ir::FuncRef>,
    paired: HashSet<Expr>,
    slot: cranelift_codegen::ir::StackSlot,
    ptr: types::Type,
}

impl Lower<'_, '_> {
    fn load(&mut self, base: Value, index: usize) -> Value {
        self.b.ins().load(
            types::F64,
            MemFlagsData::trusted(),
            base,
            (8 * index) as i32,
        )
    }

    fn call1(&mut self, name: &'static str, a: Value) -> Value {
        let f = self.refs[name];
        let inst = self.b.ins().call(f, &[a]);
        self.b.inst_results(inst)[0]
    }

    fn call2(&mut self, name: &'static str, a: Value, c: Value) -> Value {
        let f = self.refs[name];
        let inst = self.b.ins().call(f, &[a, c]);
        self.b.inst_results(inst)[0]
    }

    fn value(&mut self, e: &Expr) -> Value {
        if let Some(v) = self.memo.get(e) {
            return *v;
        }
        let v = match e {
            Expr::Const(q) => self.b.ins().f64const(to_f64(q)),
            Expr::Var(name) => {
                if let Some(i) = self.spec.x.iter().position(|n| n == &**name) {
                    self.load(self.x, i)
                } else {
                    let i = self
                        .spec
                        .p
                        .iter()
                        .position(|n| n == &**name)
                        .expect("checked by Interpreter::new");
                    self.load(self.p, i)
                }
            }
            Expr::Coef(_) => unreachable!("checked by Interpreter::new"),
            Expr::Add(xs) => {
                let mut acc = self.value(&xs[0]);
                for t in &xs[1..] {
                    let v = self.value(t);
                    acc = self.b.ins().fadd(acc, v);
                }
                acc
            }
            Expr::Mul(xs) => {
                let mut acc = self.value(&xs[0]);
                for t in &xs[1..] {
                    let v = self.value(t);
                    acc = self.b.ins().fmul(acc, v);
                }
                acc
            }
            Expr::Pow(pw) => match pw.1.as_const().and_then(as_small_integer) {
                Some(n) if n.unsigned_abs() <= i32::MAX as u64 => {
                    let base = self.value(&pw.0);
                    self.integer_power(base, n as i32)
                }
                _ => {
                    let (base, exponent) = (self.value(&pw.0), self.value(&pw.1));
                    self.call2("pow", base, exponent)
                }
            },
            Expr::Call(f, args) => {
                let a = self.value(&args[0]);
                match f {
                    Func::Sqrt => self.b.ins().sqrt(a),
                    Func::Abs => self.b.ins().fabs(a),
                    Func::Atan2 => {
                        let c = self.value(&args[1]);
                        self.call2("atan2", a, c)
                    }
                    Func::Sin | Func::Cos if self.paired.contains(&args[0]) => {
                        let addr = self.b.ins().stack_addr(self.ptr, self.slot, 0);
                        let addr_c = self.b.ins().stack_addr(self.ptr, self.slot, 8);
                        let fr = self.refs["sincos"];
                        self.b.ins().call(fr, &[a, addr, addr_c]);
                        let s = self
                            .b
                            .ins()
                            .load(types::F64, MemFlagsData::trusted(), addr, 0);
                        let c = self
                            .b
                            .ins()
                            .load(types::F64, MemFlagsData::trusted(), addr_c, 0);
                        self.memo.insert(call(Func::Sin, vec![args[0].clone()]), s);
                        self.memo.insert(call(Func::Cos, vec![args[0].clone()]), c);
                        if *f == Func::Sin { s } else { c }
                    }
                    other => self.call1(other.name(), a),
                }
            }
        };
        self.memo.insert(e.clone(), v);
        v
    }

    /// `base^k` by square-and-multiply (same order as `function::powi`).
    fn integer_power(&mut self, base: Value, k: i32) -> Value {
        let mut result: Option<Value> = None;
        let mut square = base;
        let mut n = k.unsigned_abs();
        while n > 0 {
            if n & 1 == 1 {
                result = Some(match result {
                    None => square,
                    Some(r) => self.b.ins().fmul(r, square),
                });
            }
            n >>= 1;
            if n > 0 {
                square = self.b.ins().fmul(square, square);
            }
        }
        let r = match result {
            Some(r) => r,
            None => self.b.ins().f64const(1.0),
        };
        if k < 0 {
            let one = self.b.ins().f64const(1.0);
            self.b.ins().fdiv(one, r)
        } else {
            r
        }
    }
}

impl VectorFunction for Jit {
    fn x_len(&self) -> usize {
        self.x_len
    }
    fn p_len(&self) -> usize {
        self.p_len
    }
    fn out_len(&self) -> usize {
        self.out_len
    }
    fn eval(&self, x: &[f64], p: &[f64], out: &mut [f64]) {
        assert!(x.len() == self.x_len && p.len() == self.p_len && out.len() == self.out_len);
        // SAFETY: the slices have exactly the lengths the code reads and
        // writes (checked above); the code only touches x[0..x_len],
        // p[0..p_len] and out[0..out_len].
        unsafe { (self.code)(x.as_ptr(), p.as_ptr(), out.as_mut_ptr()) }
    }
}
