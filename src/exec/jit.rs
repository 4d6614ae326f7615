//! Native code for vector fields and template bases, compiled with
//! Cranelift.
//!
//! Two functions are generated from the same expressions. The point
//! function has the C signature `void f(const double *x, const double *p,
//! double *out)`. The batch function evaluates pairs of points in SIMD
//! lanes (`f64x2`) over arrays laid out structure-of-arrays (see
//! [`VectorFunction::eval_batch`]); every lane performs exactly the
//! point function's sequence of IEEE operations, so the two agree bit for
//! bit (a test checks it). Lowering walks
//! the canonical expression DAG with a memo keyed by the expression itself,
//! so every common subexpression is computed once (and every input loaded
//! once). Integer powers become multiplications by square-and-multiply, in
//! the same order as [`super::function::powi`], so that the interpreter and
//! the JIT round identically. `sin` and `cos` are inline (one range
//! reduction gives both, see `Lower::sincos`; faster than the libm
//! `sincos` call, see docs/design.md),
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
/// `(x, p, out, n, pairs)`: points `0..2·pairs` of arrays with `n` points.
type BatchFn = unsafe extern "C" fn(*const f64, *const f64, *mut f64, u64, u64);

/// A JIT-compiled [`VectorFunction`]. The machine code lives as long as
/// this value: dropping it frees the code (cranelift-jit otherwise keeps
/// every module's memory for the rest of the process, and an online
/// planner compiles its fields anew for each layout).
pub struct Jit {
    module: std::mem::ManuallyDrop<JITModule>,
    code: RawFn,
    batch: BatchFn,
    x_len: usize,
    p_len: usize,
    out_len: usize,
}

// SAFETY: after `finalize_definitions` the module is only kept to own
// the code's memory (freed when the `Jit` drops); nothing reads or writes
// it through `&self`. The compiled functions read their inputs and write
// their outputs only, and call nothing but the thread-safe C library
// functions of `imports`, so calling them from several threads at once is
// sound.
unsafe impl Send for Jit {}
// SAFETY: as for `Send`: `&Jit` only exposes calls of immutable code.
unsafe impl Sync for Jit {}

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

/// Pairs of points per iteration of the batch function's loop.
const UNROLL: usize = 2;

/// How many points one evaluation of the generated code handles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Width {
    /// One point, scalar `f64` values.
    One,
    /// Two points in the lanes of `f64x2` values.
    Two,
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
        let point = define(&mut module, &ids, spec, Width::One)?;
        let batch = define(&mut module, &ids, spec, Width::Two)?;
        module.finalize_definitions().map_err(err)?;
        // SAFETY: each pointer is the entry of a function defined above, in
        // the platform's C calling convention, with the signature of its
        // type: (ptr, ptr, ptr) -> () and (ptr, ptr, ptr, i64, i64) -> ().
        let code = unsafe {
            std::mem::transmute::<*const u8, RawFn>(module.get_finalized_function(point))
        };
        let batch = unsafe {
            std::mem::transmute::<*const u8, BatchFn>(module.get_finalized_function(batch))
        };
        Ok(Jit {
            module: std::mem::ManuallyDrop::new(module),
            code,
            batch,
            x_len: spec.x.len(),
            p_len: spec.p.len(),
            out_len: spec.outputs.len(),
        })
    }
}

impl Drop for Jit {
    fn drop(&mut self) {
        // SAFETY: the module's code is reachable only through `code` and
        // `batch`, which are private to this value and go with it; a call
        // through them borrows `self`, so none runs while it is dropped.
        unsafe { std::mem::ManuallyDrop::take(&mut self.module).free_memory() }
    }
}

/// Defines the point function (`Width::One`) or the batch function
/// (`Width::Two`: a loop over pairs of points) of `spec` in `module`.
fn define(
    module: &mut JITModule,
    ids: &HashMap<&'static str, FuncId>,
    spec: &FunctionSpec,
    width: Width,
) -> Result<FuncId, CompileError> {
    let ptr = module.target_config().pointer_type();
    let mut sig = module.make_signature();
    for _ in 0..3 {
        sig.params.push(AbiParam::new(ptr));
    }
    if width == Width::Two {
        sig.params.push(AbiParam::new(types::I64));
        sig.params.push(AbiParam::new(types::I64));
    }
    let name = match width {
        Width::One => "reachbc_field",
        Width::Two => "reachbc_field_x2",
    };
    let id = module
        .declare_function(name, Linkage::Local, &sig)
        .map_err(err)?;
    let mut ctx = module.make_context();
    ctx.func.signature = sig;
    let mut fctx = FunctionBuilderContext::new();
    {
        let mut b = FunctionBuilder::new(&mut ctx.func, &mut fctx);
        let entry = b.create_block();
        b.append_block_params_for_function_params(entry);
        b.switch_to_block(entry);
        let params = b.block_params(entry).to_vec();
        let mut refs = HashMap::new();
        for (name, fid) in ids {
            refs.insert(*name, module.declare_func_in_func(*fid, b.func));
        }
        let slot =
            b.create_sized_stack_slot(StackSlotData::new(StackSlotKind::ExplicitSlot, 16, 3));
        let mut lower = Lower {
            b,
            memo: HashMap::new(),
            spec,
            x_at: Vec::new(),
            p: params[1],
            p_splat: Vec::new(),
            refs,
            slot,
            ptr,
            width,
        };
        match width {
            Width::One => {
                lower.x_at = (0..spec.x.len())
                    .map(|i| (params[0], 8 * i as i32))
                    .collect();
                let outputs: Vec<Value> = spec.outputs.iter().map(|e| lower.value(e)).collect();
                for (k, v) in outputs.into_iter().enumerate() {
                    lower
                        .b
                        .ins()
                        .store(MemFlagsData::trusted(), v, params[2], (8 * k) as i32);
                }
                lower.b.ins().return_(&[]);
            }
            Width::Two => lower.batch_loop(&params),
        }
        lower.b.seal_all_blocks();
        lower.b.finalize(module.target_config());
    }
    module
        .define_function(id, &mut ctx)
        .map_err(|e| CompileError(format!("JIT: {e:?}")))?;
    module.clear_context(&mut ctx);
    Ok(id)
}

struct Lower<'a, 'b> {
    b: FunctionBuilder<'b>,
    memo: HashMap<Expr, Value>,
    spec: &'a FunctionSpec,
    /// Where each `x` input is read: base address and byte offset.
    x_at: Vec<(Value, i32)>,
    /// The `p` argument (read lazily by the point function).
    p: Value,
    /// The `p` inputs splat into both lanes (batch function only, loaded
    /// once before its loop).
    p_splat: Vec<Value>,
    refs: HashMap<&'static str, cranelift_codegen::ir::FuncRef>,
    slot: cranelift_codegen::ir::StackSlot,
    ptr: types::Type,
    width: Width,
}

/// Unaligned, non-trapping access: the arrays are `f64`-aligned only, and
/// the callers check every length.
fn unaligned() -> MemFlagsData {
    MemFlagsData::new().with_notrap()
}

/// Bit casts between `f64x2` and `i64x2` (same lanes, so endianness is moot).
fn lanes() -> MemFlagsData {
    MemFlagsData::new().with_endianness(cranelift_codegen::ir::Endianness::Little)
}

impl Lower<'_, '_> {
    /// The batch function's body: `pairs` iterations, each over the points
    /// `2j, 2j+1` of structure-of-arrays inputs with `n` points.
    fn batch_loop(&mut self, params: &[Value]) {
        use cranelift_codegen::ir::condcodes::IntCC;
        let (x, p, out, n, pairs) = (params[0], params[1], params[2], params[3], params[4]);
        let stride = self.b.ins().imul_imm_u(n, 8);
        let row = |b: &mut FunctionBuilder<'_>, base: Value, i: usize| {
            let offset = b.ins().imul_imm_u(stride, i as i64);
            b.ins().iadd(base, offset)
        };
        let x_rows: Vec<Value> = (0..self.spec.x.len())
            .map(|i| row(&mut self.b, x, i))
            .collect();
        let out_rows: Vec<Value> = (0..self.spec.outputs.len())
            .map(|k| row(&mut self.b, out, k))
            .collect();
        self.p_splat = (0..self.spec.p.len())
            .map(|i| {
                let v = self
                    .b
                    .ins()
                    .load(types::F64, MemFlagsData::trusted(), p, (8 * i) as i32);
                self.b.ins().splat(types::F64X2, v)
            })
            .collect();
        let header = self.b.create_block();
        let body = self.b.create_block();
        let exit = self.b.create_block();
        self.b.append_block_param(header, types::I64);
        self.b.append_block_param(header, types::I64);
        let zero = self.b.ins().iconst(types::I64, 0);
        self.b.ins().jump(header, &[zero.into(), pairs.into()]);

        self.b.switch_to_block(header);
        let (offset, left) = (
            self.b.block_params(header)[0],
            self.b.block_params(header)[1],
        );
        let more = self.b.ins().icmp_imm_u(IntCC::NotEqual, left, 0);
        self.b.ins().brif(more, body, &[], exit, &[]);

        self.b.switch_to_block(body);
        for half in 0..UNROLL as i32 {
            // Each pair of points is its own DAG: no value is shared
            // between them except the loop-invariant ones.
            self.memo.clear();
            self.x_at = x_rows
                .iter()
                .map(|&r| (self.b.ins().iadd(r, offset), 16 * half))
                .collect();
            let outputs: Vec<Value> = self.spec.outputs.iter().map(|e| self.value(e)).collect();
            for (v, &r) in outputs.into_iter().zip(&out_rows) {
                let at = self.b.ins().iadd(r, offset);
                self.b.ins().store(unaligned(), v, at, 16 * half);
            }
        }
        let next = self.b.ins().iadd_imm_u(offset, 16 * UNROLL as i64);
        let rest = self.b.ins().iadd_imm_s(left, -1);
        self.b.ins().jump(header, &[next.into(), rest.into()]);

        self.b.switch_to_block(exit);
        self.b.ins().return_(&[]);
    }

    /// A constant in every lane.
    fn constant(&mut self, v: f64) -> Value {
        let c = self.b.ins().f64const(v);
        match self.width {
            Width::One => c,
            Width::Two => self.b.ins().splat(types::F64X2, c),
        }
    }

    /// `f(a)` through the C library, lane by lane.
    fn call1(&mut self, name: &'static str, a: Value) -> Value {
        self.per_lane(&[a], |l, args| {
            let f = l.refs[name];
            let inst = l.b.ins().call(f, args);
            l.b.inst_results(inst)[0]
        })
    }

    /// `f(a, c)` through the C library, lane by lane.
    fn call2(&mut self, name: &'static str, a: Value, c: Value) -> Value {
        self.per_lane(&[a, c], |l, args| {
            let f = l.refs[name];
            let inst = l.b.ins().call(f, args);
            l.b.inst_results(inst)[0]
        })
    }

    /// Applies the scalar lowering `f` to each lane of `args`.
    fn per_lane(
        &mut self,
        args: &[Value],
        mut f: impl FnMut(&mut Self, &[Value]) -> Value,
    ) -> Value {
        match self.width {
            Width::One => f(self, args),
            Width::Two => {
                let mut result = None;
                for lane in 0..2u8 {
                    let scalars: Vec<Value> = args
                        .iter()
                        .map(|&a| self.b.ins().extractlane(a, lane))
                        .collect();
                    let r = f(self, &scalars);
                    result = Some(match result {
                        None => self.b.ins().splat(types::F64X2, r),
                        Some(v) => self.b.ins().insertlane(v, r, lane),
                    });
                }
                result.expect("two lanes")
            }
        }
    }

    fn input(&mut self, name: &str) -> Value {
        if let Some(i) = self.spec.x.iter().position(|n| n == name) {
            let (base, offset) = self.x_at[i];
            return match self.width {
                Width::One => self
                    .b
                    .ins()
                    .load(types::F64, MemFlagsData::trusted(), base, offset),
                Width::Two => self.b.ins().load(types::F64X2, unaligned(), base, offset),
            };
        }
        let i = self
            .spec
            .p
            .iter()
            .position(|n| n == name)
            .expect("checked by Interpreter::new");
        match self.width {
            Width::One => {
                self.b
                    .ins()
                    .load(types::F64, MemFlagsData::trusted(), self.p, (8 * i) as i32)
            }
            Width::Two => self.p_splat[i],
        }
    }

    fn value(&mut self, e: &Expr) -> Value {
        if let Some(v) = self.memo.get(e) {
            return *v;
        }
        let v = match e {
            Expr::Const(q) => self.constant(to_f64(q)),
            Expr::Var(name) => self.input(name),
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
                    Func::Exp => self.exp(a),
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

    /// `kernel(a)` where `|a| < limit` (in every lane), else `fallback(a)`
    /// (scalar, C library). The point function branches on `a`; the batch
    /// function runs the kernel on both lanes when both are in range, and
    /// otherwise the point function's code lane by lane, so each lane gets
    /// exactly what the point function computes. NaN fails the `<` test.
    fn guarded(
        &mut self,
        a: Value,
        limit: f64,
        results: usize,
        kernel: &dyn Fn(&mut Self, Value) -> Vec<Value>,
        fallback: &dyn Fn(&mut Self, Value) -> Vec<Value>,
    ) -> Vec<Value> {
        use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
        let ty = match self.width {
            Width::One => types::F64,
            Width::Two => types::F64X2,
        };
        let fast = self.b.create_block();
        let slow = self.b.create_block();
        let join = self.b.create_block();
        for _ in 0..results {
            self.b.append_block_param(join, ty);
        }
        let magnitude = self.b.ins().fabs(a);
        let bound = self.constant(limit);
        let small = self.b.ins().fcmp(FloatCC::LessThan, magnitude, bound);
        let in_range = match self.width {
            Width::One => small,
            Width::Two => {
                let signs = self.b.ins().vhigh_bits(types::I32, small);
                self.b.ins().icmp_imm_u(IntCC::Equal, signs, 3)
            }
        };
        self.b.ins().brif(in_range, fast, &[], slow, &[]);

        self.b.switch_to_block(fast);
        let values = kernel(self, a);
        let args: Vec<_> = values.iter().map(|&v| v.into()).collect();
        self.b.ins().jump(join, &args);

        self.b.switch_to_block(slow);
        let values = match self.width {
            Width::One => fallback(self, a),
            Width::Two => {
                self.width = Width::One;
                let mut vectors: Vec<Value> = Vec::new();
                for lane in 0..2u8 {
                    let scalar = self.b.ins().extractlane(a, lane);
                    let lane_values = self.guarded(scalar, limit, results, kernel, fallback);
                    for (k, v) in lane_values.into_iter().enumerate() {
                        if lane == 0 {
                            vectors.push(self.b.ins().splat(types::F64X2, v));
                        } else {
                            vectors[k] = self.b.ins().insertlane(vectors[k], v, lane);
                        }
                    }
                }
                self.width = Width::Two;
                vectors
            }
        };
        let args: Vec<_> = values.iter().map(|&v| v.into()).collect();
        self.b.ins().jump(join, &args);

        self.b.switch_to_block(join);
        self.b.block_params(join).to_vec()
    }

    /// `sin(a)` and `cos(a)` together, inline for `|a| < 2^16` (see
    /// [`Lower::sincos_kernel`]), the C library's `sincos` otherwise.
    fn sincos(&mut self, a: Value) -> (Value, Value) {
        let v = self.guarded(
            a,
            65536.0,
            2,
            &|l, a| {
                let (s, c) = l.sincos_kernel(a);
                vec![s, c]
            },
            &|l, a| {
                let addr = l.b.ins().stack_addr(l.ptr, l.slot, 0);
                let addr_c = l.b.ins().stack_addr(l.ptr, l.slot, 8);
                let fr = l.refs["sincos"];
                l.b.ins().call(fr, &[a, addr, addr_c]);
                let s = l.b.ins().load(types::F64, MemFlagsData::trusted(), addr, 0);
                let c =
                    l.b.ins()
                        .load(types::F64, MemFlagsData::trusted(), addr_c, 0);
                vec![s, c]
            },
        );
        (v[0], v[1])
    }

    /// `exp(a)`, inline for `|a| < 708` (see [`Lower::exp_kernel`]), the C
    /// library's otherwise.
    fn exp(&mut self, a: Value) -> Value {
        self.guarded(a, 708.0, 1, &|l, a| vec![l.exp_kernel(a)], &|l, a| {
            vec![l.call1("exp", a)]
        })[0]
    }

    /// fdlibm's `exp` for `|a| < 708`, in either width: `k = round(a/ln 2)`
    /// (by adding and subtracting `1.5·2^52`, see [`Lower::sincos_kernel`]),
    /// `r = (a - k·ln2_hi) - k·ln2_lo` (the first product is exact: `ln2_hi`
    /// has 32 trailing zero bits and `|k| < 2^11`), the rational
    /// approximation `1 - ((lo - r·c/(2 - c)) - hi)` of `e^r`, and the exact
    /// scaling by `2^k` (a normal number for `|k| <= 1022`, and so is the
    /// result: `e^-708 > 2^-1022`). Error below one ulp, as fdlibm's.
    fn exp_kernel(&mut self, a: Value) -> Value {
        let int_ty = match self.width {
            Width::One => types::I64,
            Width::Two => types::I64X2,
        };
        let float_ty = match self.width {
            Width::One => types::F64,
            Width::Two => types::F64X2,
        };
        let inv_ln2 = self.constant(f64::from_bits(0x3FF7_1547_652B_82FE));
        let scaled = self.b.ins().fmul(a, inv_ln2);
        let magic = self.constant(6755399441055744.0);
        let shifted = self.b.ins().fadd(scaled, magic);
        let k = self.b.ins().fsub(shifted, magic);
        let ln2_hi = self.constant(f64::from_bits(0x3FE6_2E42_FEE0_0000));
        let ln2_lo = self.constant(f64::from_bits(0x3DEA_39EF_3579_3C76));
        let khi = self.b.ins().fmul(k, ln2_hi);
        let hi = self.b.ins().fsub(a, khi);
        let lo = self.b.ins().fmul(k, ln2_lo);
        let r = self.b.ins().fsub(hi, lo);
        let t = self.b.ins().fmul(r, r);
        let p = [
            f64::from_bits(0x3FC5_5555_5555_553E),
            f64::from_bits(0xBF66_C16C_16BE_BD93),
            f64::from_bits(0x3F11_566A_AF25_DE2C),
            f64::from_bits(0xBEBB_BD41_C5D2_6BF1),
            f64::from_bits(0x3E66_3769_72BE_A4D0),
        ];
        let mut acc = self.constant(p[4]);
        for &q in p[..4].iter().rev() {
            let m = self.b.ins().fmul(acc, t);
            let qv = self.constant(q);
            acc = self.b.ins().fadd(m, qv);
        }
        // c = r - t·P(t); y = 1 - ((lo - r·c/(2 - c)) - hi)
        let tp = self.b.ins().fmul(t, acc);
        let c = self.b.ins().fsub(r, tp);
        let rc = self.b.ins().fmul(r, c);
        let two = self.constant(2.0);
        let denominator = self.b.ins().fsub(two, c);
        let q = self.b.ins().fdiv(rc, denominator);
        let inner = self.b.ins().fsub(lo, q);
        let inner = self.b.ins().fsub(inner, hi);
        let one = self.constant(1.0);
        let y = self.b.ins().fsub(one, inner);
        // 2^k: the low bits of `shifted` are k (two's complement), so
        // (bits + 1023) << 52 is the exponent field of 2^k.
        let flags = match self.width {
            Width::One => MemFlagsData::new(),
            Width::Two => lanes(),
        };
        let bits = self.b.ins().bitcast(int_ty, flags, shifted);
        let bias = match self.width {
            Width::One => self.b.ins().iconst(types::I64, 1023),
            Width::Two => {
                let c = self.b.ins().iconst(types::I64, 1023);
                self.b.ins().splat(types::I64X2, c)
            }
        };
        let biased = self.b.ins().iadd(bits, bias);
        let exponent = self.b.ins().ishl_imm_u(biased, 52);
        let scale = self.b.ins().bitcast(float_ty, flags, exponent);
        self.b.ins().fmul(y, scale)
    }

    /// `sin(a)` and `cos(a)` for `|a| < 2^16` in either width: the reduction
    /// and kernels of [`Lower::sincos_reduced`], then the quadrant's swap
    /// and signs, branch-free (in the batch function as bit operations: a
    /// sign flip by `xor` is `fneg` bit for bit).
    fn sincos_kernel(&mut self, a: Value) -> (Value, Value) {
        use cranelift_codegen::ir::condcodes::IntCC;
        let (sin_r, cos_r, shifted) = self.sincos_reduced(a);
        // Quadrant q = k mod 4: (sin, cos) = (s, c), (c, -s), (-s, -c), (-c, s).
        if self.width == Width::One {
            let bits = self
                .b
                .ins()
                .bitcast(types::I64, MemFlagsData::new(), shifted);
            let q = self.b.ins().band_imm_u(bits, 3);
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
            let c = self.b.ins().select(neg_c, nc, c0);
            return (s, c);
        }
        let int = |l: &mut Self, v: i64| {
            let c = l.b.ins().iconst(types::I64, v);
            l.b.ins().splat(types::I64X2, c)
        };
        let bits = self.b.ins().bitcast(types::I64X2, lanes(), shifted);
        let three = int(self, 3);
        let q = self.b.ins().band(bits, three);
        let one = int(self, 1);
        let two = int(self, 2);
        let odd = self.b.ins().band(q, one);
        let swap = self.b.ins().ineg(odd);
        let swap = self.b.ins().bitcast(types::F64X2, lanes(), swap);
        let s0 = self.b.ins().bitselect(swap, cos_r, sin_r);
        let c0 = self.b.ins().bitselect(swap, sin_r, cos_r);
        let high = self.b.ins().band(q, two);
        let sign_s = self.b.ins().ishl_imm_u(high, 62);
        let q1 = self.b.ins().iadd(q, one);
        let high1 = self.b.ins().band(q1, two);
        let sign_c = self.b.ins().ishl_imm_u(high1, 62);
        let flip = |l: &mut Self, v: Value, sign: Value| {
            let vi = l.b.ins().bitcast(types::I64X2, lanes(), v);
            let r = l.b.ins().bxor(vi, sign);
            l.b.ins().bitcast(types::F64X2, lanes(), r)
        };
        let s = flip(self, s0, sign_s);
        let c = flip(self, c0, sign_c);
        (s, c)
    }

    /// The reduced part of `sin`/`cos` for `|a| < 2^16`, in either width:
    /// `k = round(a·2/π)` by adding and subtracting `1.5·2^52` (exact
    /// round-half-even for `|a·2/π| < 2^51`, and `k mod 4` is then the low
    /// bits of the sum, which is returned), Cody-Waite reduction by `π/2`
    /// in three parts (fdlibm's `pio2_1..3`, each with trailing zero bits,
    /// so `k·pio2_i` is exact for `|k| < 2^20` and `a - k·pio2_1` is exact
    /// by Sterbenz's lemma), then fdlibm's minimax kernels on `[-π/4, π/4]`
    /// (error below 2^-58). Returns `(sin r, cos r, a·2/π + 1.5·2^52)`;
    /// after the quadrant's swap and signs both results are within about an
    /// ulp of the true values, as glibc's are.
    fn sincos_reduced(&mut self, a: Value) -> (Value, Value, Value) {
        let two_over_pi = self.constant(f64::from_bits(0x3FE4_5F30_6DC9_C883));
        let scaled = self.b.ins().fmul(a, two_over_pi);
        let magic = self.constant(6755399441055744.0);
        let shifted = self.b.ins().fadd(scaled, magic);
        let k = self.b.ins().fsub(shifted, magic);
        let mut r = a;
        for bits in [
            0x3FF9_21FB_5440_0000u64,
            0x3DD0_B461_1A60_0000,
            0x3BA3_198A_2E00_0000,
        ] {
            let part = self.constant(f64::from_bits(bits));
            let kp = self.b.ins().fmul(k, part);
            r = self.b.ins().fsub(r, kp);
        }
        let z = self.b.ins().fmul(r, r);
        let horner = |l: &mut Self, coefficients: &[f64]| {
            let mut acc = l.constant(coefficients[coefficients.len() - 1]);
            for &q in coefficients[..coefficients.len() - 1].iter().rev() {
                let t = l.b.ins().fmul(acc, z);
                let qv = l.constant(q);
                acc = l.b.ins().fadd(t, qv);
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
        let ps = horner(self, &sin_c);
        let rz = self.b.ins().fmul(r, z);
        let t = self.b.ins().fmul(rz, ps);
        let sin_r = self.b.ins().fadd(r, t);
        // cos r = 1 - (z/2 - z^2 C(z))
        let pc = horner(self, &cos_c);
        let z2 = self.b.ins().fmul(z, z);
        let t = self.b.ins().fmul(z2, pc);
        let half = self.constant(0.5);
        let hz = self.b.ins().fmul(half, z);
        let inner = self.b.ins().fsub(hz, t);
        let one = self.constant(1.0);
        let cos_r = self.b.ins().fsub(one, inner);
        (sin_r, cos_r, shifted)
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
            None => self.constant(1.0),
        };
        if k < 0 {
            let one = self.constant(1.0);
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
    fn eval_batch(&self, n: usize, xs: &[f64], p: &[f64], out: &mut [f64]) {
        assert!(
            xs.len() == n * self.x_len && p.len() == self.p_len && out.len() == n * self.out_len
        );
        // SAFETY: with the lengths checked above, the code reads
        // xs[i·n + j] and writes out[k·n + j] for j below n rounded down
        // to a multiple of 2·UNROLL only, and
        // p[0..p_len].
        unsafe {
            (self.batch)(
                xs.as_ptr(),
                p.as_ptr(),
                out.as_mut_ptr(),
                n as u64,
                (n / (2 * UNROLL)) as u64,
            )
        }
        for j in n - n % (2 * UNROLL)..n {
            super::function::eval_point_of_batch(self, n, j, xs, p, out);
        }
    }
}
