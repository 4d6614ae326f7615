//! Native code for vector fields and template bases, compiled with
//! Cranelift.
//!
//! The generated function has the C signature
//! `void f(const double *x, const double *p, double *out)`. Lowering walks
//! the canonical expression DAG with a memo keyed by the expression itself,
//! so every common subexpression is computed once (and every input loaded
//! once). Integer powers become multiplications by square-and-multiply, in
//! the same order as [`super::function::powi`], so that the interpreter and
//! the JIT round identically. `sin` and `cos` are inline (one range
//! reduction gives both, see `Lower::sincos`; measured 1.27 times the
//! throughput of the libm `sincos` call on the car's held-input field),
//! falling back to the C library's `sincos` for large arguments; other
//! transcendental functions call the platform libm, the same routines the
//! interpreter uses.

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
use std::collections::HashMap;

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

struct Lower<'a, 'b> {
    b: FunctionBuilder<'b>,
    memo: HashMap<Expr, Value>,
    spec: &'a FunctionSpec,
    x: Value,
    p: Value,
    refs: HashMap<&'static str, cranelift_codegen::ir::FuncRef>,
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
                    Func::Sin | Func::Cos => {
                        let (s, c) = self.sincos(a);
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

    /// `sin(a)` and `cos(a)` together, inline for `|a| < 2^16`: Cody-Waite
    /// reduction by `π/2` in three parts (fdlibm's `pio2_1..3`, each with
    /// trailing zero bits, so `k·pio2_i` is exact for `|k| < 2^20` and
    /// `a - k·pio2_1` is exact by Sterbenz's lemma), then fdlibm's minimax
    /// kernels on `[-π/4, π/4]` (error below 2^-58) and the quadrant's
    /// swap and signs, branch-free. Both results are within about an ulp of
    /// the true values, as glibc's are. Larger, infinite and NaN arguments
    /// call the C library's `sincos` (NaN fails the `<` test).
    fn sincos(&mut self, a: Value) -> (Value, Value) {
        use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
        let fast = self.b.create_block();
        let slow = self.b.create_block();
        let join = self.b.create_block();
        self.b.append_block_param(join, types::F64);
        self.b.append_block_param(join, types::F64);
        let magnitude = self.b.ins().fabs(a);
        let limit = self.b.ins().f64const(65536.0);
        let small = self.b.ins().fcmp(FloatCC::LessThan, magnitude, limit);
        self.b.ins().brif(small, fast, &[], slow, &[]);

        self.b.switch_to_block(fast);
        let c = |b: &mut FunctionBuilder<'_>, v: f64| b.ins().f64const(v);
        let two_over_pi = c(&mut self.b, f64::from_bits(0x3FE4_5F30_6DC9_C883));
        let scaled = self.b.ins().fmul(a, two_over_pi);
        let k = self.b.ins().nearest(scaled);
        let mut r = a;
        for bits in [
            0x3FF9_21FB_5440_0000u64,
            0x3DD0_B461_1A60_0000,
            0x3BA3_198A_2E00_0000,
        ] {
            let part = c(&mut self.b, f64::from_bits(bits));
            let kp = self.b.ins().fmul(k, part);
            r = self.b.ins().fsub(r, kp);
        }
        let z = self.b.ins().fmul(r, r);
        let horner = |b: &mut FunctionBuilder<'_>, coefficients: &[f64]| {
            let mut acc = b.ins().f64const(coefficients[coefficients.len() - 1]);
            for &q in coefficients[..coefficients.len() - 1].iter().rev() {
                let t = b.ins().fmul(acc, z);
                let qv = b.ins().f64const(q);
                acc = b.ins().fadd(t, qv);
            }
            acc
        };
        // fdlibm's __kernel_sin S1..S6 and __kernel_cos C1..C6, bit for bit.
        let sin_c: [f64; 6] = [
            f64::from_bits(0xBFC5555555555549),
            f64::from_bits(0x3F8111111110F8A6),
            f64::from_bits(0xBF2A01A019C161D5),
            f64::from_bits(0x3EC71DE357B1FE7D),
            f64::from_bits(0xBE5AE5E68A2B9CEB),
            f64::from_bits(0x3DE5D93A5ACFD57C),
        ];
        let cos_c: [f64; 6] = [
            f64::from_bits(0x3FA555555555554C),
            f64::from_bits(0xBF56C16C16C15177),
            f64::from_bits(0x3EFA01A019CB1590),
            f64::from_bits(0xBE927E4F809C52AD),
            f64::from_bits(0x3E21EE9EBDB4B1C4),
            f64::from_bits(0xBDA8FAE9BE8838D4),
        ];
        // sin r = r + r z S(z)
        let ps = horner(&mut self.b, &sin_c);
        let rz = self.b.ins().fmul(r, z);
        let t = self.b.ins().fmul(rz, ps);
        let sin_r = self.b.ins().fadd(r, t);
        // cos r = 1 - (z/2 - z^2 C(z))
        let pc = horner(&mut self.b, &cos_c);
        let z2 = self.b.ins().fmul(z, z);
        let t = self.b.ins().fmul(z2, pc);
        let half = c(&mut self.b, 0.5);
        let hz = self.b.ins().fmul(half, z);
        let inner = self.b.ins().fsub(hz, t);
        let one = c(&mut self.b, 1.0);
        let cos_r = self.b.ins().fsub(one, inner);
        // Quadrant q = k mod 4: (sin, cos) = (s, c), (c, -s), (-s, -c), (-c, s).
        let ki = self.b.ins().fcvt_to_sint(types::I64, k);
        let q = self.b.ins().band_imm_u(ki, 3);
        let odd = self.b.ins().band_imm_u(q, 1);
        let swap = self.b.ins().icmp_imm_u(IntCC::NotEqual, odd, 0);
        let s0 = self.b.ins().select(swap, cos_r, sin_r);
        let c0 = self.b.ins().select(swap, sin_r, cos_r);
        let high = self.b.ins().band_imm_u(q, 2);
        let neg_s = self.b.ins().icmp_imm_u(IntCC::NotEqual, high, 0);
        let q1 = self.b.ins().iadd_imm_u(q, 1);
        let high1 = self.b.ins().band_imm_u(q1, 2);
        let neg_c = self.b.ins().icmp_imm_u(IntCC::NotEqual, high1, 0);
        let ns = self.b.ins().fneg(s0);
        let nc = self.b.ins().fneg(c0);
        let s = self.b.ins().select(neg_s, ns, s0);
        let cv = self.b.ins().select(neg_c, nc, c0);
        self.b.ins().jump(join, &[s.into(), cv.into()]);

        self.b.switch_to_block(slow);
        let addr = self.b.ins().stack_addr(self.ptr, self.slot, 0);
        let addr_c = self.b.ins().stack_addr(self.ptr, self.slot, 8);
        let fr = self.refs["sincos"];
        self.b.ins().call(fr, &[a, addr, addr_c]);
        let s = self
            .b
            .ins()
            .load(types::F64, MemFlagsData::trusted(), addr, 0);
        let cv = self
            .b
            .ins()
            .load(types::F64, MemFlagsData::trusted(), addr_c, 0);
        self.b.ins().jump(join, &[s.into(), cv.into()]);

        self.b.switch_to_block(join);
        let params = self.b.block_params(join);
        (params[0], params[1])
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
