; reachbc 0.1.0: spec `car`, problem `step`, certificate `too_tight`
; condition `init` (working-region mode): B(x) <= 0 for every x in the initial set X0
; this file asserts the negation of the condition
; B(x) = -0.05 - x + 5*y^2
; dialect: z3, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :produce-models true)
(set-logic QF_NRA)
(declare-fun x () Real)
(declare-fun y () Real)
(declare-fun theta () Real)
(assert (<= (- 0.1) x))
(assert (<= x 0.1))
(assert (<= (- 0.1) y))
(assert (<= y 0.1))
(assert (<= (- 0.05) theta))
(assert (<= theta 0.05))
(assert (> (+ (- 0.05) (* (- 1.0) x) (* 5.0 (* y y))) 0.0))
(check-sat)
(exit)
