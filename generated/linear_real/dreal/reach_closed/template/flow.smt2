; reachbc 0.1.0: spec `linear_real`, problem `reach_closed`, template with coefficients declared as constants
; condition `flow` (closed mode): dB/dt = grad B . f < 0 for every x in Xb with B(x) = 0
; this file asserts the negation of the condition
; dialect: dreal, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :precision 0.001)
(set-logic QF_NRA)
(declare-fun x () Real)
(declare-fun y () Real)
(declare-fun a0 () Real)
(declare-fun a1 () Real)
(declare-fun a2 () Real)
(declare-fun a3 () Real)
(declare-fun a4 () Real)
(declare-fun a5 () Real)
(assert (<= (- 1.25) x))
(assert (<= x 1.25))
(assert (<= (- 1.25) y))
(assert (<= y 1.25))
(assert (= (+ a0 (* a1 x) (* a2 y) (* a3 (* x x)) (* a4 x y) (* a5 (* y y))) 0.0))
(assert (>= (+ (* (- 1.0) a1 x) (* (- 2.0) a2 y) (* (- 2.0) a3 (* x x)) (* (- 3.0) a4 x y) (* (- 4.0) a5 (* y y))) 0.0))
(check-sat)
(exit)
