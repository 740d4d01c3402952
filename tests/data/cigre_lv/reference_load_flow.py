# An independent balanced load flow of the CIGRE LV residential feeder grid-connected
# (tests/cases/cigre_lv_test.cpp compares the simulator's steady start with its figures): one phase,
# referred to the LV side, the 20 kV grid (2.828 + j2.828 ohm) and the transformer (0.0032 +
# j0.0128 ohm) in series, the 17 lines from lines.csv, the six loads constant PQ, solved by a
# fixed point on the nodal equations to 1e-12 V. Written from the CSVs alone, numpy only; run with
# python3 tests/data/cigre_lv/reference_load_flow.py. Its output (the test's figures):
#   R1 0.9769501319808496, R10 0.9273373037038386, R15 0.9126581145308279, R18 0.9195989695063939
#   intake at the source emf: P 399.6 kW Q 146.1 kvar; into R0: P 398.303753 kW Q 144.802242 kvar
# (SOURCE.md's own sweep: 0.9770, 0.9273, 0.9127, 0.9196, 399.6 kW, 146.1 kvar.)
import csv, cmath, math
D='/work/shared/data/cigre_lv_residential/'
lines=list(csv.DictReader(open(D+'lines.csv')))
loads=list(csv.DictReader(open(D+'loads.csv')))
Vb=400/math.sqrt(3)
n=20000/400
zs=complex(2.828427,2.828427)/n**2   # MV source referred to LV
zt=complex(0.0032,0.0128)
buses=['R1']+[f'R{k}' for k in range(2,19)]
idx={b:i for i,b in enumerate(buses)}
N=len(buses)
import numpy as np
Y=np.zeros((N,N),complex)
def br(a,b,z):
    y=1/z; Y[a,a]+=y; Y[b,b]+=y; Y[a,b]-=y; Y[b,a]-=y
for l in lines:
    br(idx[l['from_bus']],idx[l['to_bus']],complex(float(l['length_km'])*float(l['r_ohm_per_km']),float(l['length_km'])*float(l['x_ohm_per_km'])))
ysrc=1/(zs+zt); Y[0,0]+=ysrc
S=np.zeros(N,complex)
for L in loads: S[idx[L['bus']]]+=complex(float(L['p_kw']),float(L['q_kvar']))*1e3/3
E=Vb
V=np.full(N,E,complex)
for it in range(200):
    I=np.conj(S/V)
    Vn=np.linalg.solve(Y,-I+np.eye(N)[0]*ysrc*E)
    if np.max(abs(Vn-V))<1e-12: V=Vn;break
    V=Vn
print('iterations',it)
for b in ['R1','R10','R15','R18']: print(b,abs(V[idx[b]])/Vb)
Ii=(E-V[0])*ysrc
Sin=3*E*np.conj(Ii)
print('intake at the source emf: P %.1f kW Q %.1f kvar'%(Sin.real/1e3,Sin.imag/1e3))
S0 = Sin - 3 * abs(Ii)**2 * zs  # less the source impedance's losses: into R0
print('into R0: P %.6f kW Q %.6f kvar' % (S0.real / 1e3, S0.imag / 1e3))
