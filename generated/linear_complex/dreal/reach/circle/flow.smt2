; reachbc 0.1.0: spec `linear_complex`, problem `reach`, certificate `circle`
; condition `flow` (closed mode): dB/dt = grad B . f < 0 for every x in Xb with B(x) = 0
; this file asserts the negation of the condition
; B(x) = -0.5 + x^2 + y^2
; dialect: dreal, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :precision 0.001)
(set-logic QF_NRA)
(declare-fun x () Real)
(declare-fun y () Real)
(assert (<= (- 1.0) x))
(assert (<= x 1.0))
(assert (<= (- 0.5) y))
(assert (<= y 0.5))
(assert (= (+ (- 0.5) (* x x) (* y y)) 0.0))
(assert (>= (+ (* 1.6 x y) (* (- 0.4) (* y y))) 0.0))
(check-sat)
(exit)
