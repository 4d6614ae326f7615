; reachbc 0.1.0: spec `linear_real`, problem `reach_hull`, template with coefficients declared as constants
; condition `flow` (working-region mode): dB/dt = grad B . f < 0 for every x in Xb with B(x) = 0
; this file asserts the negation of the condition
; dialect: z3, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :produce-models true)
(set-logic QF_NRA)
(declare-fun x () Real)
(declare-fun y () Real)
(declare-fun a0 () Real)
(declare-fun a1 () Real)
(declare-fun a2 () Real)
(declare-fun a3 () Real)
(declare-fun a4 () Real)
(declare-fun a5 () Real)
(assert (<= (- 0.1) x))
(assert (<= x 1.1))
(assert (<= (- 0.35) y))
(assert (<= y 0.35))
(assert (<= (- 0.35) (+ x y)))
(assert (<= (+ x y) 1.35))
(assert (<= (- 0.35) (+ x (* (- 1.0) y))))
(assert (<= (+ x (* (- 1.0) y)) 1.35))
(assert (= (+ a0 (* a1 x) (* a2 y) (* a3 (* x x)) (* a4 x y) (* a5 (* y y))) 0.0))
(assert (>= (+ (* (- 1.0) a1 x) (* (- 2.0) a2 y) (* (- 2.0) a3 (* x x)) (* (- 3.0) a4 x y) (* (- 4.0) a5 (* y y))) 0.0))
(check-sat)
(exit)
