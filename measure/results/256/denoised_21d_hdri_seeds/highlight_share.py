import numpy as np, sys
sys.path.insert(0,'.')
from measure.denoised import _layers
from measure.imageio import read_exr
from measure import metrics
d='/work/out/hdri_seeds2_fg'
ref=(read_exr(f'{d}/hdri_reference_256_2048spp_seed0.exr')[...,:3].astype(float)+read_exr(f'{d}/hdri_reference_256_2048spp_seed1.exr')[...,:3].astype(float))/2
calm=metrics.without_highlights(ref)
print('highlight pixels', (~calm).sum(), 'ref max', ref.max())
for seed in (2,3,4,5):
  for eng in ('cycles','ours','variant'):
    L=_layers(f'{d}/hdri_5s_seed{seed}_{eng}.exr')
    for kind in ('Noisy Image','Combined'):
        img=L[kind][...,:3].astype(float)
        se=((img-ref)**2).mean(-1)
        tot=se.sum(); hl=se[~calm].sum()
        top=np.sort(se.ravel())[::-1]
        print(seed, eng, kind[:5], 'rmse %.4f'%np.sqrt(se.mean()), 'highlight share %.2f'%(hl/tot), 'top100 share %.2f'%(top[:100].sum()/tot))
