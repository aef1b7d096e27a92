world: {bounds: [0, 0, 10000, 10000], walls: [[[5000, 0], [5000, 9000]]]}
flows:
  - {name: f0, source: {rect: [10, 10, 100, 100]}, goals: [{rect: [9000, 10, 9040, 100]}], initial: 1}
  - {name: f1, source: {rect: [10, 10, 100, 100]}, goals: [{rect: [9050, 10, 9090, 100]}], initial: 1}
  - {name: f2, source: {rect: [10, 10, 100, 100]}, goals: [{rect: [9100, 10, 9140, 100]}], initial: 1}
  - {name: f3, source: {rect: [10, 10, 100, 100]}, goals: [{rect: [9150, 10, 9190, 100]}], initial: 1}
  - {name: f4, source: {rect: [10, 10, 100, 100]}, goals: [{rect: [9200, 10, 9240, 100]}], initial: 1}
  - {name: f5, source: {rect: [10, 10, 100, 100]}, goals: [{rect: [9250, 10, 9290, 100]}], initial: 1}
  - {name: f6, source: {rect: [10, 10, 100, 100]}, goals: [{rect: [9300, 10, 9340, 100]}], initial: 1}
  - {name: f7, source: {rect: [10, 10, 100, 100]}, goals: [{rect: [9350, 10, 9390, 100]}], initial: 1}
