; reachbc 0.1.0: spec `linear_real`, problem `reach_hull`, certificate `valid`
; condition `flow` (working-region mode): dB/dt = grad B . f < 0 for every x in Xb with B(x) = 0
; this file asserts the negation of the condition
; B(x) = -1.1 + x^2 + y^2
; dialect: cvc5, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :produce-models true)
(set-logic QF_NRA)
(declare-fun x () Real)
(declare-fun y () Real)
(assert (<= (- 0.1) x))
(assert (<= x 1.1))
(assert (<= (- 0.35) y))
(assert (<= y 0.35))
(assert (<= (- 0.35) (+ x y)))
(assert (<= (+ x y) 1.35))
(assert (<= (- 0.35) (+ x (* (- 1.0) y))))
(assert (<= (+ x (* (- 1.0) y)) 1.35))
(assert (= (+ (- 1.1) (* x x) (* y y)) 0.0))
(assert (>= (+ (* (- 2.0) (* x x)) (* (- 4.0) (* y y))) 0.0))
(check-sat)
(exit)
