; reachbc 0.1.0: spec `linear_complex`, problem `reach`, certificate `valid`
; condition `flow` (closed mode): dB/dt = grad B . f < 0 for every x in Xb with B(x) = 0
; this file asserts the negation of the condition
; B(x) = -1.75 + 5*x*y + 3.5*x^2 + 15*y^2
; dialect: z3, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :produce-models true)
(set-logic QF_NRA)
(declare-fun x () Real)
(declare-fun y () Real)
(assert (<= (- 1.0) x))
(assert (<= x 1.0))
(assert (<= (- 0.5) y))
(assert (<= y 0.5))
(assert (= (+ (- 1.75) (* 5.0 x y) (* 3.5 (* x x)) (* 15.0 (* y y))) 0.0))
(assert (>= (+ (* (- 1.0) (* x x)) (* (- 1.0) (* y y))) 0.0))
(check-sat)
(exit)
