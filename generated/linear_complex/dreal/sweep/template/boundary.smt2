; reachbc 0.1.0: spec `linear_complex`, problem `sweep`, template with coefficients declared as constants
; condition `boundary` (closed mode): B(x) > 0 for every x on the boundary of the working region Xb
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
(assert (<= (- 3.0) x))
(assert (<= x 3.0))
(assert (<= (- 3.0) y))
(assert (<= y 3.0))
(assert (or (= x (- 3.0)) (= x 3.0) (= y (- 3.0)) (= y 3.0)))
(assert (<= (+ a0 (* a1 x) (* a2 y) (* a3 (* x x)) (* a4 x y) (* a5 (* y y))) 0.0))
(check-sat)
(exit)
