station: {name: x}
parts: []
