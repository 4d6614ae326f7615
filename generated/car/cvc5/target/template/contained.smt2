; reachbc 0.1.0: spec `car`, problem `target`, template with coefficients declared as constants
; condition `contained` (working-region mode): the initial set X0 lies inside the working region Xb
; this file asserts the negation of the condition
; dialect: cvc5, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :produce-models true)
(set-logic QF_NRA)
(declare-fun x () Real)
(declare-fun y () Real)
(declare-fun theta () Real)
(declare-fun a0 () Real)
(declare-fun a1 () Real)
(declare-fun a2 () Real)
(declare-fun a3 () Real)
(declare-fun a4 () Real)
(declare-fun a5 () Real)
(declare-fun a6 () Real)
(declare-fun a7 () Real)
(declare-fun a8 () Real)
(declare-fun a9 () Real)
(assert (<= (- 0.1) x))
(assert (<= x 0.1))
(assert (<= (- 0.1) y))
(assert (<= y 0.1))
(assert (<= 0.7 theta))
(assert (<= theta 0.9))
(assert (not (and (<= (- 20.0) x) (<= x 20.0) (<= (- 20.0) y) (<= y 20.0) (<= (- 1.0) theta) (<= theta 7.5))))
(check-sat)
(exit)
