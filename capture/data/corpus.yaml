# Languages of the synthetic pretraining corpus (capture/sim/corpus.py, read by training/pretrain.py). Each reads,
# take by take, in its `voices` in turn ([eSpeak NG voice, words a minute, pitch 0-100, pitch range 0-100]), either
# the simulator's English grammar (`script: simulator`, capture/sim/script.py) or random sentences of 3 to 8 of its
# `words`. `phonemes` renames eSpeak mnemonics that the simulator's viseme table (capture/sim/visemes.py, written for
# English) would misread. English uses none of the simulated performers' voices (en-us+f3, en-us+m3).
en:
  script: simulator
  voices: [[en+f2, 160, 60, 60], [en-gb-x-rp+f4, 150, 64, 55], [en-us+m1, 155, 40, 55], [en-gb-scotland+m2, 150, 36, 60],
           [en-us-nyc+f5, 170, 58, 60]]
cmn:
  voices: [[cmn+f3, 165, 62, 60], [cmn+f2, 150, 58, 65], [cmn+f4, 175, 66, 55], [cmn+m3, 155, 38, 55]]
  phonemes: {y: u, yE: e, X: x, s.: S, ts.: tS, z.: Z, o-: o}
  words: [我们, 你们, 他们, 今天, 明天, 昨天, 现在, 时候, 学校, 老师, 学生, 朋友, 妈妈, 爸爸, 孩子, 家里, 工作, 公司,
          时间, 问题, 东西, 地方, 中国, 北京, 上海, 城市, 国家, 世界, 生活, 事情, 喜欢, 知道, 觉得, 希望, 开始, 结束,
          回来, 出去, 看见, 听说, 吃饭, 喝水, 睡觉, 说话, 唱歌, 跳舞, 读书, 写字, 买菜, 做饭, 电话, 电脑, 手机, 音乐,
          电影, 新闻, 天气, 下雨, 太阳, 月亮, 春天, 夏天, 秋天, 冬天, 早上, 晚上, 中午, 周末, 一起, 已经, 还是, 可以,
          应该, 非常, 特别, 真的, 一点, 很多, 所有, 每天, 漂亮, 高兴, 快乐, 容易, 困难, 重要, 简单, 安静, 热闹, 干净,
          苹果, 米饭, 面条, 鸡蛋, 牛奶, 茶叶, 咖啡, 水果, 绿色, 红色, 办法, 机会, 经验, 历史, 文化, 语言, 故事, 声音,
          颜色, 身体, 医院, 医生, 银行, 商店, 飞机, 火车, 汽车, 自行车, 马路, 公园]
