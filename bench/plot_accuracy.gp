# gnuplot -e "case='dam2d'; dir='docs'" bench/plot_accuracy.gp
set terminal pngcairo size 720,480
set output sprintf("%s/accuracy_%s.png", dir, case)
set logscale x
set xlabel "wall time of the run (s)"
set ylabel "error"
set title sprintf("%s: error vs time (Pareto front in red)", case)
set key below
plot sprintf("%s/accuracy_%s.dat", dir, case) using 1:2 with points pt 7 ps 1.2 lc rgb "#5577aa" title "setting", \
     "" using ($3 == 1 ? $1 : 1/0):2 with points pt 7 ps 1.8 lc rgb "#cc3333" title "on the Pareto front", \
     "" using 1:2:4 with labels offset 0,1 font ",8" notitle
