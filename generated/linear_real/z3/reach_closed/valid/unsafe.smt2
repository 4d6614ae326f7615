; reachbc 0.1.0: spec `linear_real`, problem `reach_closed`, certificate `valid`
; condition `unsafe` (closed mode): B(x) > 0 for every x in the unsafe set Xu within the working region Xb
; this file asserts the negation of the condition
; B(x) = -1.1 + x^2 + y^2
; dialect: z3, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :produce-models true)
(set-logic QF_NRA)
(declare-fun x () Real)
(declare-fun y () Real)
(assert (<= (- 2.0) x))
(assert (<= x 2.0))
(assert (<= (- 2.0) y))
(assert (<= y 2.0))
(assert (not (and (<= (- 1.25) x) (<= x 1.25) (<= (- 1.25) y) (<= y 1.25))))
(assert (<= (- 1.25) x))
(assert (<= x 1.25))
(assert (<= (- 1.25) y))
(assert (<= y 1.25))
(assert (<= (+ (- 1.1) (* x x) (* y y)) 0.0))
(check-sat)
(exit)
