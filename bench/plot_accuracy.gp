# SPDX-License-Identifier: MIT
# gnuplot -e "case='dam2d'; dir='docs'" bench/plot_accuracy.gp
# Error against run time, both on log axes (a bad setting can be 100x off);
# only the Pareto front is labelled, so the labels stay readable.
set terminal pngcairo size 800,520
set output sprintf("%s/accuracy_%s.png", dir, case)
set logscale xy
set xlabel "wall time of the run (s)"
set ylabel "error (the case's figure, docs/accuracy.md)"
set title sprintf("%s: error vs time (Pareto front in red, labelled)", case)
set key below
set grid
plot sprintf("%s/accuracy_%s.dat", dir, case) using 1:2 with points pt 7 ps 1.0 lc rgb "#5577aa" title "setting", \
     "" using ($3 == 1 ? $1 : 1/0):2 with linespoints pt 7 ps 1.6 lc rgb "#cc3333" title "on the Pareto front", \
     "" using ($3 == 1 ? $1 : 1/0):2:4 with labels offset 0,1.1 font ",9" notitle
